"""antnav's typed face: ``antnav/__init__.pyi`` declares every name ``antnav/__init__.py`` loads
lazily, with its real type, so a user's type checker sees ``antnav.Swarm`` and the rest as
what they are rather than as Any (the package is typed: py.typed)."""

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import antnav

ROOT = Path(__file__).resolve().parents[1]
STUB = ROOT / "antnav" / "__init__.pyi"


def _stub_names() -> dict[str, str | None]:
    """Each name the stub declares -> the module it re-exports it from (None: annotated)."""
    names: dict[str, str | None] = {}
    for node in ast.parse(STUB.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            assert node.level == 1, ast.unparse(node)
            for alias in node.names:
                # "X as X": the explicit re-export a stub needs (PEP 484)
                assert alias.asname == alias.name, ast.unparse(node)
                names[alias.name] = f"antnav.{node.module}"
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = None
        else:
            raise AssertionError(f"the stub holds more than its names: {ast.unparse(node)}")
    return names


def test_the_stub_declares_exactly_the_lazy_names_from_their_modules():
    names = _stub_names()
    assert set(names) == {*antnav._LAZY, "__version__"}
    assert {n: m for n, m in names.items() if m is not None} == antnav._LAZY


# What a user's code does with the API; none of it runs, the type checker reads it.
GOOD = """\
from typing import Any

import antnav

swarm: antnav.Swarm = antnav.Swarm("fig6b", 2, ticks=10)
tick: int = swarm.tick
stepped: antnav.Swarm = swarm.step(5)
run: antnav.Run = antnav.run(scenario="fig6b", robots=2, ticks=10, seed=1, progress=False)
totals: dict[str, Any] = run.totals
loaded: antnav.Run = antnav.Run.load("runs/example")
robots: antnav.Table = loaded.robots
sweep: antnav.SweepResult = antnav.sweep(["table4"], seeds=1, scale=0.2)
profile: antnav.Profile = antnav.load_profile("default")
version: str = antnav.__version__
"""

# Each line a mistake that a face typed as Any would let through.
BAD = """\
import antnav

tick: str = antnav.Swarm("fig6b").tick
totals: int = antnav.run(ticks=10).totals
loaded: int = antnav.Run.load("runs/example")
version: int = antnav.__version__
antnav.no_such_name
"""


def test_a_type_checker_sees_the_api_with_its_types(tmp_path):
    """One mypy run (a cold cache of its own: it reads numpy's, zenoh's ... types, which takes
    a while) over both files: the good one is clean, every line of the bad one is an error."""
    (tmp_path / "good.py").write_text(GOOD)
    (tmp_path / "bad.py").write_text(BAD)
    # The checkout under test, wherever an editable install points; the project's
    # configuration (its missing-import overrides) for what mypy reads of antnav.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
         "--cache-dir", str(tmp_path / "cache"), "--no-error-summary", "--no-pretty",
         "--hide-error-context", "good.py", "bad.py"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    errors = [line for line in done.stdout.splitlines() if ": error: " in line]
    assert done.returncode == 1, done.stdout + done.stderr
    assert not [e for e in errors if not e.startswith("bad.py:")], done.stdout
    codes = {int(e.split(":")[1]): e.rsplit("[", 1)[-1].rstrip("]") for e in errors}
    assert codes == {3: "assignment", 4: "assignment", 5: "assignment", 6: "assignment",
                     7: "attr-defined"}, textwrap.indent(done.stdout, "  ")
