"""docs/model.md against the code: the signal table, the parameter table, and every section and
tag that the repository cites resolves to a place in it."""

import importlib.util
import re
from pathlib import Path

import pytest

from ehadata.params import PlantParameters

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "docs" / "model.md"
#: Where the repository's own text lives (generated data and the virtual environment excluded).
SOURCES = ("ehadata", "tests", "generators", "benchmarks", "analysis", "datasets", "docs")
SUFFIXES = (".py", ".md", ".toml", ".ipynb")
#: "docs/model.md §5.4.8", "docs/model.md 5.2": a section of docs/model.md.
SECTION_CITE = re.compile(r"docs/model\.md ?§? ?(\d+(?:\.\d+)*)")
TAG_CITE = re.compile(r"\b(DEF|RES)-(\d+)\b")


def _repository_texts():
    files = [ROOT / "README.md", ROOT / "CHANGELOG.md"]
    for top in SOURCES:
        files += [p for p in (ROOT / top).rglob("*") if p.suffix in SUFFIXES and p.is_file()]
    return {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8") for p in files if p.exists()}


def _load_signal_table():
    spec = importlib.util.spec_from_file_location("signal_table", ROOT / "docs" / "tools" / "signal_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_signal_table_is_the_code_s():
    tool = _load_signal_table()
    text = MODEL.read_text(encoding="utf-8")
    assert tool.with_table(text) == text, "run python docs/tools/signal_table.py"
    rows = tool.signal_rows()
    names = [r[0] for r in rows]
    assert len(names) == len(set(names)) and {"position_m", "fault_active", "tde_residual_m_s3",
                                              "loe_alarm", "nuio_isolated_class"} <= set(names)


def test_the_signal_table_tool_notices_a_stale_table():
    tool = _load_signal_table()
    text = MODEL.read_text(encoding="utf-8")
    stale = text.replace("| `position_m` | m |", "| `position_m` | mm |")
    assert stale != text and tool.with_table(stale) == text


def test_parameter_table_is_the_code_s():
    section = MODEL.read_text(encoding="utf-8").split("### §1.2", 1)[1].split("\n### ", 1)[0]
    rows = re.findall(r"^\| [^|]+ \| `(\w+)` \| ([-+0-9.e]+) \|", section, re.M)
    nominal = PlantParameters()
    assert {name for name, _ in rows} == {f for f in vars(nominal)}
    for name, value in rows:
        assert float(value) == getattr(nominal, name), name


def _sections():
    return set(re.findall(r"^#+ §(\d+(?:\.\d+)*) ", MODEL.read_text(encoding="utf-8"), re.M))


def test_every_cited_section_exists():
    sections = _sections()
    assert {"0", "1.2", "5.4.8", "11", "12", "13"} <= sections
    missing, cited = {}, set()
    for path, text in _repository_texts().items():
        for number in SECTION_CITE.findall(text):
            cited.add(number.rstrip("."))
            if number.rstrip(".") not in sections:
                missing.setdefault(path, set()).add(number)
    assert not missing
    assert len(cited) > 20  # the scan finds the citations (not vacuous)


def test_every_cited_tag_is_defined():
    model = MODEL.read_text(encoding="utf-8")
    undefined, cited = {}, set()
    for path, text in _repository_texts().items():
        for kind, number in TAG_CITE.findall(text):
            cited.add(f"{kind}-{number}")
            if f"[{kind}-{number}]" not in model:
                undefined.setdefault(path, set()).add(f"{kind}-{number}")
        if "[CHK]" in text and "**[CHK]**" not in model:
            undefined.setdefault(path, set()).add("CHK")
    assert not undefined
    assert len(cited) > 30  # the scan finds the tags (not vacuous)
    index = model.split("**Tag index.**", 1)[1]
    for number in range(1, 25):
        assert f"[RES-{number}]" in model.split("## §9", 1)[1]
    assert all(f"[DEF-{n}]" in index for n in range(1, 24) if n != 16)


@pytest.mark.parametrize("name", ["docs/model.md", "docs/reproduction.md", "CHANGELOG.md", "CITATION.cff"])
def test_user_documents_cite_nothing_outside_the_repository(name):
    text = (ROOT / name).read_text(encoding="utf-8")
    assert "SPEC" not in text
    assert not re.search(r"\bissue \d|\bthe issue\b", text, re.I)


#: Every text of the repository cites docs/model.md, never SPEC.md or a development log; the
#: tests that look for such words hold them as patterns.
GUARDS = ("tests/test_docs.py", "tests/test_cli_help.py")


def test_user_texts_cite_no_spec_and_no_issue():
    offending = {}
    texts = {p: t for p, t in _repository_texts().items() if p not in GUARDS}
    for path, text in texts.items():
        hits = re.findall(r"\bSPEC\b", text) + re.findall(r"\bissue \d+|\bthe issue\b", text, re.I)
        if hits:
            offending[path] = hits
    assert len(texts) > 150 and not offending, offending


def _load_system_figure():
    spec = importlib.util.spec_from_file_location("system_figure", ROOT / "docs" / "tools" / "system_figure.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_system_figure_has_no_overlapping_text_and_is_svg(tmp_path):
    import xml.etree.ElementTree as ET

    tool = _load_system_figure()
    assert tool.overlaps(tool.build()) == []
    path = tool.write(tmp_path / "system.svg")
    for svg in (path, ROOT / "docs" / "system.svg"):
        assert ET.parse(svg).getroot().tag.endswith("svg")


def test_the_overlap_check_can_fail():
    tool = _load_system_figure()
    fig = tool.build()
    ax = fig.axes[0]
    ax.text(50, 47.5, "a label dropped on the plant box", fontsize=9)   # over the actuator box's text
    assert tool.overlaps(fig)
