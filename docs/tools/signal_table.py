"""Write the "Signals" table of docs/model.md (§13) from the code's ``SignalSpec``s.

    python docs/tools/signal_table.py           # rewrite the table in docs/model.md
    python docs/tools/signal_table.py --check   # exit 1 if the table is out of date

The table lists the signals every run records (states, command, measurements, reference,
ground truth) and those each controller logs, with unit, group and the controllers that log
them.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

MODEL_MD = Path(__file__).resolve().parents[1] / "model.md"
START = "<!-- signal-table:start -->"
END = "<!-- signal-table:end -->"
#: A description's reference to a section of this document, however the code spells it.
_SECTION = re.compile(r"docs/model\.md ?§? ?(?=\d)")


def _where(names: list[str], families: dict[str, list[str]]) -> str:
    """Controller names, with a whole family written ``chN-*``."""
    out, left = [], list(names)
    for family, members in families.items():
        if len(members) > 1 and all(m in left for m in members):
            out.append(f"{family}-*")
            left = [n for n in left if n not in members]
    return ", ".join(out + left)


def signal_rows() -> list[tuple[str, str, str, str, str]]:
    """(name, unit, group, where, meaning) of every signal, in recording order."""
    from ehadata.controllers import CONTROLLERS
    from ehadata.simulation import BASE_SPECS, TRUTH_SPECS

    rows = {spec.name: (spec, ["every run"]) for spec in BASE_SPECS + TRUTH_SPECS}
    families: dict[str, list[str]] = {}
    for name, cls in CONTROLLERS.items():
        families.setdefault(name.split("-")[0], []).append(name)
        for spec in cls.signals:
            rows.setdefault(spec.name, (spec, []))[1].append(name)
    table = []
    for spec, where in rows.values():
        meaning = _SECTION.sub("§", spec.description)
        if spec.channels:
            meaning += f"; channels: {', '.join(spec.channels)}"
        table.append((spec.name, spec.unit, spec.group,
                      "every run" if where == ["every run"] else _where(where, families), meaning))
    return table


def signal_table() -> str:
    """The markdown table."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = ["| name | unit | group | where | meaning |", "|---|---|---|---|---|"]
    for name, unit, group, where, meaning in signal_rows():
        lines.append(f"| `{name}` | {cell(unit)} | {group} | {where} | {cell(meaning)} |")
    return "\n".join(lines)


def with_table(text: str) -> str:
    """``text`` (docs/model.md) with the table between its markers replaced."""
    head, sep, rest = text.partition(START)
    _, sep2, tail = rest.partition(END)
    if not sep or not sep2:
        raise ValueError(f"{MODEL_MD} has no {START} ... {END} markers")
    return f"{head}{START}\n{signal_table()}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that the table is current")
    args = parser.parse_args(argv)
    text = MODEL_MD.read_text(encoding="utf-8")
    new = with_table(text)
    if args.check:
        if new != text:
            print(f"{MODEL_MD}: the signal table is out of date; run {Path(__file__).name}", file=sys.stderr)
            return 1
        return 0
    MODEL_MD.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
