"""Sub-commands of the ``ehadata`` CLI, one module each (see :mod:`ehadata.cli`).

Every sub-command's help is plain text and ends with at least one example command
(:func:`help_layout`).
"""

from __future__ import annotations

import argparse
import textwrap


class HelpFormatter(argparse.HelpFormatter):
    """Fills prose paragraphs to the terminal width; keeps a paragraph with an indented line
    (an example, a list of choices) exactly as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = textwrap.dedent(text).strip("\n").split("\n\n")
        filled = [textwrap.indent(p, indent) if any(line.startswith(" ") for line in p.splitlines())
                  else textwrap.fill(" ".join(p.split()), width, initial_indent=indent, subsequent_indent=indent)
                  for p in paragraphs]
        return "\n\n".join(filled)


def help_layout(*examples: str, notes: str = "") -> dict:
    """Keyword arguments of ``add_parser`` that end a sub-command's help with ``notes`` and the
    ``examples`` (whole command lines, one a line, under "example:" or "examples:")."""
    heading = "examples:" if len(examples) > 1 else "example:"
    epilog = (notes.strip("\n") + "\n\n" if notes else "") + heading + "\n" + "\n".join(f"  {e}" for e in examples)
    return {"formatter_class": HelpFormatter, "epilog": epilog}
