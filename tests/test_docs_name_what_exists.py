"""The user's manual names only what exists: every file, folder and module the README and the
docs point at is there, and the README's layout lists every module of the package."""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The manual; docs/research keeps a search's history, whose files may have moved since.
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
FOLDERS = ("antnav/", "world/", "robot/", "pheromone/", "tests/", "bench/", "tools/",
           "examples/", "docs/", ".ci/")
# A file by its kind; a word like world/info without one is a Zenoh key, not a path.
FILE = re.compile(r"\.(py|pyi|md|toml|json|csv|txt|sh|png|html|js|css|npz|mcap|yaml)$")
# The recordings' schema names (docs/VIEWER.md) read like modules and are not: "antnav.Act".
SCHEMA = re.compile(r"antnav\.[A-Z]\w*$")


def _quoted(page: Path) -> list[str]:
    """Everything the page puts in backticks (code spans), and its fenced blocks' words."""
    text = page.read_text()
    blocks = re.findall(r"^```[a-z0-9]*\n(.*?)^```", text, re.S | re.M)
    spans = re.findall(r"`([^`\n]+)`", re.sub(r"^```.*?^```", "", text, flags=re.S | re.M))
    return spans + [word for block in blocks for word in block.split()]


def _paths(page: Path) -> set[str]:
    found = set()
    for quoted in _quoted(page):
        for word in re.split(r"[\s(),:;'\"=]+", quoted):
            word = word.rstrip(".")
            word = word.split("#")[0]
            if word.startswith(FOLDERS) and (FILE.search(word) or word.endswith("/")) \
                    and not any(c in word for c in "*<{") and "/v1" not in word:
                found.add(word)
    return found


def _modules(page: Path) -> set[str]:
    found = set()
    for quoted in _quoted(page):
        found |= set(re.findall(r"\bantnav(?:\.[A-Za-z_][A-Za-z0-9_]*)+", quoted))
    return {m for m in found if m != "antnav.py" and not (page.name == "VIEWER.md"
                                                          and SCHEMA.match(m))}


def _resolves(dotted: str) -> bool:
    """A module, or an attribute of one (antnav.Swarm, antnav.world.scenario.robot_count)."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        module = ".".join(parts[:cut])
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            continue
        obj = importlib.import_module(module)
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_path_a_page_names_exists(page):
    missing = sorted(p for p in _paths(page) if not (ROOT / p).exists())
    assert not missing, f"{page.name} names what is not there: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_module_a_page_names_imports(page):
    missing = sorted(m for m in _modules(page) if not _resolves(m))
    assert not missing, f"{page.name} names modules that do not exist: {missing}"


def _layout_block() -> str:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Layout", 1)[1]
    return re.search(r"^```\n(.*?)^```", section, re.S | re.M).group(1)


def test_the_readmes_layout_lists_every_module_and_folder_of_the_package():
    block = _layout_block()
    listed = set(re.findall(r"^\s*([A-Za-z_][\w.]*/?)", block, re.M))
    listed |= {w for line in block.splitlines() for w in re.findall(r"\b[\w]+\.py\b", line)}
    ours = {p.name + "/" for p in (ROOT / "antnav").iterdir()
            if p.is_dir() and (p / "__init__.py").exists()}
    ours |= {p.name for p in (ROOT / "antnav").glob("*.py") if p.name != "__init__.py"}
    assert not sorted(ours - listed), f"README's layout leaves out {sorted(ours - listed)}"
    for entry in re.findall(r"^([A-Za-z_.][\w.]*/?)\s", block, re.M):  # the top-level rows
        assert (ROOT / entry).exists(), f"README's layout names {entry}, which is not there"
