"""Every ``python -m antnav.experiments`` command the docs print parses, and names files and
profiles that exist: a documented command that no longer runs fails here."""

import re
import shlex
from pathlib import Path

import pytest

from antnav.base.settings import load_profile
from antnav.experiments.__main__ import parse_args

ROOT = Path(__file__).resolve().parents[1]
PREFIX = "python -m antnav.experiments "
# A command may set environment variables before it (ANTNAV_ALLOW_RESERVED_SEEDS=1 python ...).
START = re.compile(r"(?:[A-Z][A-Z0-9_]*=\S*\s+)*" + re.escape(PREFIX))
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])
VARIANTS = sorted((ROOT / "antnav" / "experiments" / "variants").glob("*.toml"))


def _joined(lines: list[str]) -> list[str]:
    """Lines with their backslash continuations joined."""
    out: list[str] = []
    carry = ""
    for line in lines:
        line = line.rstrip()
        if line.endswith("\\"):
            carry += line[:-1] + " "
            continue
        out.append(carry + line)
        carry = ""
    return out


def _commands(text: str, comment: str = "") -> list[str]:
    """Command lines in fenced code blocks (or, ``comment``, in comment lines starting with
    it), and inline ones in backticks that give options."""
    found = []
    if comment:
        lines = [line[len(comment):] for line in text.splitlines() if line.startswith(comment)]
        found += [c for c in _joined(lines) if PREFIX in c]
    else:
        for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, re.S | re.M):
            found += [c for c in _joined(block.splitlines()) if PREFIX in c]
        for inline in re.findall(r"`(python -m antnav\.experiments [^`]*)`", text):
            inline = " ".join(inline.split())
            if " --" in inline and "..." not in inline:  # a full command, not a sketch
                found.append(inline)
    return [c[START.search(c).start():] for c in found]


def _all() -> list[tuple[str, str]]:
    out = []
    for page in PAGES:
        out += [(str(page.relative_to(ROOT)), c) for c in _commands(page.read_text())]
    for path in VARIANTS:
        out += [(str(path.relative_to(ROOT)), c) for c in _commands(path.read_text(), "#")]
    return out


COMMANDS = _all()


def test_the_docs_print_the_commands_of_every_search():
    pages = {page for page, _ in COMMANDS}
    assert "docs/EXPERIMENTS.md" in pages
    assert sum(1 for _, c in COMMANDS if " calibrate " in c) >= 8
    assert len(COMMANDS) >= 20


@pytest.mark.parametrize("page,command", COMMANDS, ids=[f"{p}:{i}" for i, (p, _) in
                                                        enumerate(COMMANDS)])
def test_a_documented_command_parses_and_names_what_exists(page, command, monkeypatch):
    words = shlex.split(command, comments=True)
    while "=" in words[0]:  # the environment the command sets, as the shell would
        name, _, value = words.pop(0).partition("=")
        monkeypatch.setenv(name, value)
    argv = words[3:]
    try:
        args = parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f"{page}: `{command}` does not parse (exit {exc.code})")
    for name in ("variants", "scenario"):
        path = getattr(args, name, None)
        if path is not None and str(path).startswith(("antnav/", "tools/")):
            assert (ROOT / path).is_file(), f"{page}: `{command}`: no file {path}"
    for name in ("profile", "base"):
        value = getattr(args, name, None)
        if value is not None:
            load_profile(value)  # a ProfileError names what is wrong
