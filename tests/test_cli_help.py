"""Every command's help is plain text and ends with example commands that the parser accepts."""

import argparse
import re
import shlex
from pathlib import Path

import pytest

from ehadata.cli import COMMAND_MODULES, build_parser

ROOT = Path(__file__).resolve().parents[1]
PARSER = build_parser()
COMMANDS = next(a for a in PARSER._actions if isinstance(a, argparse._SubParsersAction)).choices


def _examples(help_text: str) -> list[str]:
    block = re.search(r"^examples?:\n((?:  ehadata .*\n?)+)", help_text, re.M)
    assert block, "no 'example:' block of 'ehadata ...' lines"
    return [line.strip() for line in block.group(1).splitlines()]


@pytest.mark.parametrize("name", ["", *COMMANDS])
def test_help_is_plain_text_with_a_runnable_example(name):
    text = (COMMANDS[name] if name else PARSER).format_help()
    assert "`" not in text
    assert "SPEC" not in text
    for example in _examples(text):
        argv = shlex.split(example)[1:]
        assert not name or argv[0] == name, example
        args = PARSER.parse_args(argv)  # a usage error would exit with status 2
        for value in vars(args).values():
            if isinstance(value, (str, Path)) and str(value).startswith("generators/"):
                assert (ROOT / value).is_file(), example


def test_every_command_module_registers_its_command():
    assert sorted(COMMANDS) == sorted(m.replace("_", "-") for m in COMMAND_MODULES)
