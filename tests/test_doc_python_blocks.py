"""The docs' Python runs, and RELIABILITY.md's table names tests that exist.

Every ```python block of the manual (README.md and docs/*.md; docs/API.md and
docs/SCENARIOS.md have tests of their own, test_api_doc.py and test_scenario_doc.py) and every
``python -c "..."`` a page prints compiles, and each of its imports resolves. A fenced block
is run in a scratch folder unless the page says, in an HTML comment just before its fence,
why it cannot be: ``<!-- not run: needs a SLURM cluster (dask_jobqueue) -->``. A module that
is not installed here is allowed only in a block so marked whose reason names that module.
A ``python -c`` is a command and is always run (a bash block's marker skips its commands).

docs/RELIABILITY.md's "Faults and promises" table says which test holds each promise
(``tests/test_x.py::test_name``) or "not tested"; every test it, or the rest of the page,
names must exist, so the table cannot drift from the tests.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OWN_TESTS = {"API.md", "SCENARIOS.md"}  # test_api_doc.py, test_scenario_doc.py
PAGES = sorted(p for p in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
               if p.name not in OWN_TESTS)
FENCE = re.compile(r"^```([a-z0-9]*)\n(.*?)^```", re.S | re.M)
MARKER = re.compile(r"<!--\s*not run:\s*(.*?)\s*-->\s*\Z", re.S)
# python -c "..." (double quotes; shell escapes inside them undone below).
PYTHON_C = re.compile(r'python3? -c "((?:[^"\\]|\\.)*)"', re.S)
RUN_TIMEOUT_S = 60


@dataclass(frozen=True)
class Snippet:
    page: str
    line: int
    kind: str  # "block" (a ```python block) or "python -c"
    code: str
    not_run: str | None  # the page's reason, when it says the snippet is not run

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}:{'block' if self.kind == 'block' else 'python-c'}"


def _marker(text: str, start: int) -> str | None:
    found = MARKER.search(text[:start].rstrip())
    return found.group(1) if found else None


def _unshell(quoted: str) -> str:
    """A double-quoted shell word's contents as the shell hands them to python."""
    quoted = quoted.replace("\\\n", "")
    return re.sub(r'\\([\\"$`])', r"\1", quoted)


def _snippets(page: Path) -> list[Snippet]:
    text = page.read_text()
    name = str(page.relative_to(ROOT))
    out: list[Snippet] = []
    fenced: list[tuple[int, int]] = []
    for block in FENCE.finditer(text):
        fenced.append(block.span())
        line = text.count("\n", 0, block.start()) + 1
        reason = _marker(text, block.start())
        if block.group(1) == "python":
            out.append(Snippet(name, line, "block", block.group(2), reason))
        elif block.group(1) in ("bash", "sh", "console", ""):
            for cmd in PYTHON_C.finditer(block.group(2)):
                at = line + 1 + block.group(2).count("\n", 0, cmd.start())
                out.append(Snippet(name, at, "python -c", _unshell(cmd.group(1)), reason))
    # Inline ones, in the page's prose (`python -c "..."`).
    for cmd in PYTHON_C.finditer(text):
        if not any(a <= cmd.start() < b for a, b in fenced):
            at = text.count("\n", 0, cmd.start()) + 1
            out.append(Snippet(name, at, "python -c", _unshell(cmd.group(1)), None))
    return out


SNIPPETS = [s for page in PAGES for s in _snippets(page)]
BLOCKS = [s for s in SNIPPETS if s.kind == "block"]


def test_the_pages_have_the_snippets_this_test_knows_of():
    """A guard on the parsing: the blocks and commands known today are found."""
    ids = {(s.page, s.kind) for s in SNIPPETS}
    assert ("README.md", "block") in ids
    assert ("docs/DEPLOY.md", "block") in ids and ("docs/DEPLOY.md", "python -c") in ids
    assert ("docs/EXPERIMENTS.md", "block") in ids and ("docs/CONFIG.md", "python -c") in ids


@pytest.mark.parametrize("snippet", SNIPPETS, ids=lambda s: s.id)
def test_every_snippet_compiles(snippet):
    compile(snippet.code, snippet.id, "exec")


def _imports(code: str) -> list[tuple[str, list[str]]]:
    """(module, names taken from it) for every import statement, at any depth."""
    found = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.module, [alias.name for alias in node.names]))
    return found


def _unresolved(module: str, names: list[str]) -> str | None:
    """Why ``from module import names`` (or ``import module``) would fail, or None."""
    top = module.split(".")[0]
    if importlib.util.find_spec(top) is None:
        return f"{top} is not installed"
    if top != "antnav":
        # Someone else's package: that it is installed is enough (importing it may be slow).
        try:
            spec = importlib.util.find_spec(module)
        except ModuleNotFoundError:
            spec = None
        return None if spec is not None else f"no module {module}"
    try:
        obj = importlib.import_module(module)
    except ImportError as error:
        return f"import {module}: {error}"
    for name in names:
        if name == "*" or hasattr(obj, name):
            continue
        try:
            spec = importlib.util.find_spec(f"{module}.{name}")
        except ModuleNotFoundError:  # module is not a package
            spec = None
        if spec is None:
            return f"cannot import name {name!r} from {module}"
    return None


@pytest.mark.parametrize("snippet", SNIPPETS, ids=lambda s: s.id)
def test_every_import_resolves(snippet):
    wrong = []
    for module, names in _imports(snippet.code):
        why = _unresolved(module, names)
        if why is None:
            continue
        top = module.split(".")[0]
        if why.endswith("is not installed") and snippet.not_run and top in snippet.not_run:
            continue  # an optional dependency of a block the page says is not run here
        wrong.append(why)
    assert not wrong, f"{snippet.id}: {wrong}"


def _run(code: str, where: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.run([sys.executable, "-c", code], cwd=where, env=env,
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)


@pytest.mark.parametrize("snippet", SNIPPETS, ids=lambda s: s.id)
def test_every_snippet_runs_unless_the_page_says_why_not(snippet, tmp_path):
    if snippet.not_run is not None:
        assert snippet.not_run.strip(), f"{snippet.id}: a 'not run' marker without a reason"
        pytest.skip(f"the page says: {snippet.not_run}")
    done = _run(snippet.code, tmp_path)
    assert done.returncode == 0, f"{snippet.id} exited {done.returncode}:\n{done.stderr[-3000:]}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_not_run_marker_stands_before_a_code_block(page):
    """A marker left behind when its block moved or went would skip nothing, silently."""
    text = page.read_text()
    for marker in re.finditer(r"<!--\s*not run:", text):
        after = text[marker.start():]
        end = after.index("-->") + 3
        assert re.match(r"\s*```(python|bash|sh|console)?\n", after[end:]), \
            f"{page.name}:{text.count(chr(10), 0, marker.start()) + 1}: marker before no block"


# --- docs/RELIABILITY.md ------------------------------------------------------------------

RELIABILITY = ROOT / "docs" / "RELIABILITY.md"
TEST_REF = re.compile(r"(tests/[\w/]+\.py)((?:::\w+)+)")


def _table() -> list[dict[str, str]]:
    """The rows of the table whose header has a 'held by' column."""
    lines = RELIABILITY.read_text().splitlines()
    for at, line in enumerate(lines):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and any(c.lower() == "held by" for c in cells):
            rows = []
            for row in lines[at + 2:]:
                if not row.startswith("|"):
                    break
                values = [c.strip() for c in row.strip().strip("|").split("|")]
                rows.append(dict(zip([c.lower() for c in cells], values)))
            return rows
    raise AssertionError("docs/RELIABILITY.md has no table with a 'held by' column")


def _defined(path: Path, dotted: list[str]) -> bool:
    """Whether the module at path defines dotted (a function, or Class::method)."""
    scope: list[ast.stmt] = ast.parse(path.read_text()).body
    for at, name in enumerate(dotted):
        hits = [n for n in scope if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.ClassDef)) and n.name == name]
        if not hits:
            # A module-level alias: TestWorldStates = WorldStates.TestCase
            if at == 0 and any(isinstance(n, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id == name for t in n.targets)
                    for n in scope):
                return True
            return False
        scope = getattr(hits[0], "body", [])
    return True


def _references(text: str) -> list[str]:
    """Every tests/...py::name the text names, a bare `::name` standing for the last file."""
    text = re.sub(r"::\s*\n\s*", "::", text)  # a name broken over two lines
    out, last = [], None
    for ref in re.finditer(r"(tests/[\w/]+\.py)?((?:::\w+)+)|(tests/[\w/]+\.py)", text):
        if ref.group(3):
            last = ref.group(3)
        elif ref.group(1) or last:
            last = ref.group(1) or last
            out.append(last + ref.group(2))
    return out


def test_every_row_of_the_reliability_table_names_its_tests_or_says_not_tested():
    rows = _table()
    assert len(rows) >= 10, rows
    for row in rows:
        held = row["held by"]
        assert TEST_REF.search(held) or held.lower().startswith("not tested"), row


def test_every_test_the_reliability_page_names_exists():
    text = RELIABILITY.read_text()
    refs = _references(text)
    assert len(refs) >= 20, refs
    missing = []
    for ref in refs:
        file, *dotted = ref.split("::")
        path = ROOT / file
        if not path.is_file() or not _defined(path, dotted):
            missing.append(ref)
    assert not missing, f"docs/RELIABILITY.md names tests that do not exist: {missing}"
    # And every file it names without a test exists.
    files = set(re.findall(r"tests/[\w/]+\.py", text))
    assert not [f for f in files if not (ROOT / f).is_file()]
