"""docs/cli.md holds the reference that `python -m calibrate.cli_doc` prints from the parsers."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from calibrate.cli_doc import BEGIN, END, ORDER, cli_markdown, command_names

PAGE = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def test_docs_hold_the_generated_cli_reference():
    page = PAGE.read_text()
    assert page.count(BEGIN) == 1 and page.count(END) == 1, (
        "docs/cli.md has lost its marker comments: paste the output of "
        "`python -m calibrate.cli_doc` at the end of the page")
    generated = page[page.index(BEGIN):page.index(END) + len(END)] + "\n"
    assert generated == cli_markdown(), (
        "docs/cli.md is out of date with the parsers: replace the part between its marker "
        "comments with the output of `python -m calibrate.cli_doc`")


def test_every_command_is_documented_in_the_usual_order():
    names = command_names()
    assert names[:len(ORDER)] == [n for n in ORDER if n in names]
    text = cli_markdown()
    for name in names:
        assert f"### `calibrate {name}`" in text
        assert f"usage: calibrate {name} " in text


def test_the_reference_does_not_depend_on_the_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    narrow = cli_markdown()
    monkeypatch.delenv("COLUMNS")
    assert narrow == cli_markdown()


def test_the_module_prints_the_reference():
    out = subprocess.run([sys.executable, "-m", "calibrate.cli_doc"], capture_output=True,
                         text=True, check=True, cwd=PAGE.parents[1]).stdout
    assert out == cli_markdown()
