"""docs/cli.md and the README's command table keep in step with the command line.

docs/cli.md holds every command's ``--help`` (at ``COLUMNS=100``) between ``<!-- help: NAME -->``
and ``<!-- end help -->``; the README has one table row per command. The parser is built in
process (``installation.cli.build_parser``), so no command is started. After changing a
command's options, rewrite the help blocks with

    .venv/bin/python tests/test_docs_cli.py

(a command without a section gets one appended at the end, to move where it belongs).
"""
from __future__ import annotations

import argparse
import os
import re
from contextlib import contextmanager

import pytest

from helpers import ROOT
from installation.cli import build_parser

CLI_MD = ROOT / "docs" / "cli.md"
README = ROOT / "README.md"
WIDTH = "100"  # the terminal width the help in docs/cli.md is wrapped at
BLOCK = re.compile(r"<!-- help: (?P<name>[\w-]+) -->\n```text\n(?P<text>.*?)```\n<!-- end help -->",
                   re.S)
ROW = re.compile(r"^\| `installation (?P<name>[\w-]+)(?P<synopsis>[^`]*)` \|", re.M)


@contextmanager
def fixed_terminal():
    """argparse wraps at the terminal's width (COLUMNS) and may colour its help (Python 3.14):
    a fixed width and no colour, so that the help is the same wherever it is made."""
    saved = {k: os.environ.get(k) for k in ("COLUMNS", "NO_COLOR")}
    os.environ.update(COLUMNS=WIDTH, NO_COLOR="1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def commands() -> dict[str, argparse.ArgumentParser]:
    """Every sub-command's parser, in the order ``installation --help`` lists them."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def helps() -> dict[str, str]:
    with fixed_terminal():
        return {name: p.format_help() for name, p in commands().items()}


def usage(help_text: str) -> str:
    """The usage synopsis: the help's first paragraph."""
    return help_text.split("\n\n", 1)[0]


def squeeze(text: str) -> str:
    """Whitespace runs as one space: line breaks are the wrapping's, not the content."""
    return " ".join(text.split())


def blocks(text: str) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for m in BLOCK.finditer(text):
        found.setdefault(m["name"], []).append(m["text"])
    return found


def section(text: str, name: str) -> str:
    """docs/cli.md's section of one command: from its heading to the next heading of its level."""
    m = re.search(rf"^## `installation {re.escape(name)}`\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert m, f"docs/cli.md has no section '## `installation {name}`'"
    return m[1]


@pytest.fixture(scope="module")
def live() -> dict[str, str]:
    return helps()


@pytest.fixture(scope="module")
def cli_md() -> str:
    return CLI_MD.read_text(encoding="utf-8")


def test_every_command_has_one_help_block_and_no_other(live, cli_md):
    found = blocks(cli_md)
    assert sorted(found) == sorted(live), (
        f"docs/cli.md's help blocks are for {sorted(found)}, the commands are {sorted(live)}; "
        "run: .venv/bin/python tests/test_docs_cli.py")
    assert all(len(v) == 1 for v in found.values()), "a command has two help blocks"


def test_each_help_block_is_the_commands_help(live, cli_md):
    found = blocks(cli_md)
    stale = [name for name, text in live.items()
             if squeeze(found.get(name, [""])[0]) != squeeze(text)]
    assert not stale, (f"docs/cli.md's --help of {stale} differs from the command's; "
                       "run: .venv/bin/python tests/test_docs_cli.py")


def test_each_section_has_the_usage_and_every_option(live, cli_md):
    for name, parser in commands().items():
        text = section(cli_md, name)
        assert squeeze(usage(live[name])) in squeeze(text), f"{name}: usage not in docs/cli.md"
        for action in parser._actions:
            for option in action.option_strings:
                assert option in text, f"{name} {option} is not in docs/cli.md"


def test_the_readme_table_has_one_row_per_command_with_real_options():
    rows = ROW.findall(README.read_text(encoding="utf-8"))
    names = [name for name, _ in rows]
    parsers = commands()
    assert sorted(names) == sorted(parsers), (
        f"README table rows {names} are not one per command of {sorted(parsers)}")
    for name, synopsis in rows:
        known = {o for a in parsers[name]._actions for o in a.option_strings}
        unknown = set(re.findall(r"--[\w-]+", synopsis)) - known
        assert not unknown, f"README: installation {name} has no option {sorted(unknown)}"


def test_relative_links_in_the_readme_and_docs_lead_to_files():
    pages = [README, *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = (page.parent / target.split("#", 1)[0]).resolve()
            assert path.exists(), f"{page.relative_to(ROOT)} links to {target}, which is missing"


def write() -> list[str]:
    """Rewrite docs/cli.md's help blocks from the commands' --help; returns what changed."""
    text = CLI_MD.read_text(encoding="utf-8")
    changed = []
    for name, help_text in helps().items():
        block = f"<!-- help: {name} -->\n```text\n{help_text}```\n<!-- end help -->"
        pattern = re.compile(rf"<!-- help: {re.escape(name)} -->\n```text\n.*?```\n"
                             r"<!-- end help -->", re.S)
        if pattern.search(text):
            new = pattern.sub(lambda _, block=block: block, text, count=1)
        else:
            new = text.rstrip("\n") + f"\n\n## `installation {name}`\n\n{block}\n"
        if new != text:
            changed.append(name)
            text = new
    CLI_MD.write_text(text, encoding="utf-8")
    return changed


if __name__ == "__main__":
    print("rewrote the help of:", ", ".join(write()) or "nothing (docs/cli.md is up to date)")
