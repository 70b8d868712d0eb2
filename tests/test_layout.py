"""The installed layout: the card's components at the top, everything else under antnav, one
``antnav`` command whose subcommands are the ``python -m`` programs, and no upward import."""

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from antnav import cli

ROOT = Path(__file__).resolve().parents[1]


# Where each package's code is: installed package -> the repository folder that holds it.
PACKAGES = {"antnav": "antnav", "antnav.base": "antnav/base", "antnav.world": "world",
            "antnav.robot": "robot", "antnav.pheromone": "pheromone"}
COMPONENTS = ("world", "robot", "pheromone")


def _package_dirs() -> dict[str, str]:
    return PACKAGES


def test_everything_installs_under_the_one_name_antnav():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    setuptools = project["tool"]["setuptools"]
    assert "py-modules" not in setuptools  # launch.py is a script, not the module "launch"
    assert setuptools["packages"]["find"]["include"] == ["antnav", "antnav.*"]
    assert project["project"]["scripts"] == {"antnav": "antnav.cli:main"}


@pytest.mark.parametrize("name", COMPONENTS)
def test_a_component_is_its_top_level_folder_linked_into_antnav(name):
    """The card's world/, robot/ and pheromone/ hold the code; antnav/NAME is a link to it,
    so antnav.NAME is found at a real path by Python, mypy, editors and the wheel alike."""
    link = ROOT / "antnav" / name
    assert link.is_symlink() and link.readlink() == Path("..") / name
    assert (ROOT / name / "__init__.py").is_file()


@pytest.mark.parametrize("name", COMPONENTS)
def test_a_component_has_one_import_name_and_refuses_the_other(name):
    """From the repository's root ``import NAME`` would load a second copy of every module;
    it refuses, naming the right import, and ``python -m NAME`` is one error line."""
    done = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 1
    assert f"ImportError: {name} is antnav.{name}: import antnav.{name}" in done.stderr
    done = subprocess.run([sys.executable, "-m", name, "--help"], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"error: {name} is antnav.{name}: run python -m antnav.{name} (or antnav {name})"]
    done = subprocess.run([sys.executable, "-m", f"antnav.{name}", "--help"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 0 and f"python -m antnav.{name}" in done.stdout


USER_MODULES = ("robot", "world", "pheromone", "base")


@pytest.fixture
def users_folder(tmp_path):
    """A folder with a user's own robot.py, world.py, pheromone.py and base.py."""
    for name in USER_MODULES:
        (tmp_path / f"{name}.py").write_text(f"MINE = {name!r}\n")
    return tmp_path


def test_a_users_own_robot_py_breaks_neither_antnav_nor_is_broken_by_it(users_folder):
    code = ("import antnav, robot, world, pheromone, base\n"
            "run = antnav.run(scenario='fig6b', robots=1, ticks=20, progress=False)\n"
            "print(run.summary['ticks'], robot.MINE, world.MINE, pheromone.MINE, base.MINE)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=users_folder, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["20", "robot", "world", "pheromone", "base"]


def test_launch_py_and_the_antnav_command_run_beside_a_users_robot_py(users_folder):
    for argv in ([sys.executable, str(ROOT / "launch.py")],
                 [sys.executable, "-m", "antnav.cli", "run"]):
        done = subprocess.run([*argv, "--inprocess", "--robots", "1", "--ticks", "20",
                               "--scenario", "fig6b", "--out", str(users_folder / "out")],
                              capture_output=True, text=True, cwd=users_folder, timeout=120)
        assert done.returncode == 0, done.stderr
        assert (users_folder / "out" / "summary.json").is_file()
        for f in (users_folder / "out").rglob("*"):
            f.unlink() if f.is_file() else None


def test_every_subcommand_names_a_main_that_takes_argv():
    import importlib

    for name, (module, _, _) in cli.SUBCOMMANDS.items():
        program = importlib.import_module(module)
        assert callable(program.main), name


@pytest.mark.parametrize("sub, expect", [("run", "python launch.py"),
                                         ("experiments", "calibrate"),
                                         ("view", "--replay"),
                                         ("bridge", "--listen"),
                                         ("robot", "--connect")])
def test_a_subcommand_is_the_program_it_names(sub, expect, capsys):
    with pytest.raises(SystemExit) as done:  # argparse's --help exits 0
        cli.main([sub, "--help"])
    assert done.value.code == 0
    assert expect in capsys.readouterr().out


def test_an_unknown_subcommand_is_one_error_line_and_exit_2():
    done = subprocess.run([sys.executable, "-m", "antnav.cli", "simulate"], capture_output=True,
                          text=True, cwd=ROOT, timeout=30)
    assert done.returncode == 2
    assert done.stderr.splitlines()[0] == "error: antnav: unknown subcommand 'simulate'"


def _imports_by_folder() -> dict[str, dict[Path, set[str]]]:
    """For each repository folder of pyproject's map, each of its files' imports (at any
    depth, relative ones resolved), as installed module names."""
    out: dict[str, dict[Path, set[str]]] = {}
    for package, folder in _package_dirs().items():
        files = out.setdefault(folder, {})
        for path in _files_of(folder):
            rel = path.relative_to(ROOT / folder).with_suffix("").parts
            inside = ".".join([package, *rel[:-1]])
            files[path] = _every_import(path, inside)
    return out


def _files_of(folder: str) -> list[Path]:
    """The Python files of one package folder, leaving out those of a package inside it
    (antnav/base/ is its own floor)."""
    inner = [ROOT / f for f in PACKAGES.values() if f != folder and f.startswith(folder + "/")]
    return [p for p in sorted((ROOT / folder).rglob("*.py"))
            if not any(p.is_relative_to(d) for d in inner)]


def _floor_of(module: str) -> str | None:
    """The folder (floor) an installed module name lives in, or None: not ours."""
    best = None
    for package, folder in _package_dirs().items():
        if module == package or module.startswith(package + "."):
            if best is None or len(package) > len(best[0]):
                best = (package, folder)
    return best[1] if best else None


# The floors, from the ground up (docs/ARCHITECTURE.md): each imports only floors below it.
FLOORS = {"antnav/base": 0, "world": 1, "robot": 1, "pheromone": 1, "antnav": 2}


def test_no_import_runs_up_a_floor_or_across_the_components():
    for folder, files in _imports_by_folder().items():
        for path, names in files.items():
            for name in names:
                to = _floor_of(name)
                if to is None or to == folder:
                    continue
                where = f"{path.relative_to(ROOT)} imports {name}"
                assert FLOORS[to] < FLOORS[folder], where


def test_the_brain_imports_neither_the_world_nor_the_store_nor_the_programs():
    for path, names in _imports_by_folder()["robot"].items():
        for name in names:
            assert _floor_of(name) in (None, "antnav/base", "robot"), f"{path.name} imports {name}"


# The model (antnav.Swarm and what it returns) stands below every program that runs it.
MODEL = ("swarm", "run_inputs", "runs", "tables", "figures")
PROGRAMS = ("api", "cli", "launcher", "experiments", "viewer", "bridge", "ros2", "router",
            "protocol_docs")


def test_the_model_imports_no_program_that_runs_it():
    for module in MODEL:
        path = ROOT / "antnav" / f"{module}.py"
        for name in _every_import(path, "antnav"):
            assert name.split(".")[:2] not in [["antnav", p] for p in PROGRAMS], \
                f"antnav/{module}.py imports {name}"


def test_no_import_cycle_among_the_project_modules():
    modules: dict[str, tuple[Path, str]] = {}
    for package, folder in _package_dirs().items():
        for path in _files_of(folder):
            rel = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if rel[-1] == "__init__":
                rel.pop()
            name = ".".join([package, *rel])
            if name in modules:  # antnav's own folders are also listed by their subpackage
                continue
            modules[name] = (path, name if path.name == "__init__.py" else name.rpartition(".")[0])
    known = set(modules)
    # Every import counts, at any depth: one inside a function (loaded late, for speed) or
    # under ``if TYPE_CHECKING`` (for the type checker) still makes the two modules one knot.
    graph = {m: {n for n in _every_import(p, pkg) if n in known and n != m}
             for m, (p, pkg) in modules.items()}
    done: set[str] = set()

    def visit(module: str, stack: list[str]) -> None:
        for nxt in sorted(graph[module]):
            assert nxt not in stack, "import cycle: " + " -> ".join(
                [*stack[stack.index(nxt):], nxt])
            if nxt not in done:
                visit(nxt, [*stack, nxt])
        done.add(module)

    for module in sorted(graph):
        if module not in done:
            visit(module, [module])


def _every_import(path: Path, package: str) -> set[str]:
    """Every module ``path`` imports, at any depth of its code (a lazy import in a function
    is an arrow too), relative imports resolved against ``package``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names |= _every_import_of(node, package)
    return names


def _every_import_of(node: ast.Import | ast.ImportFrom, package: str) -> set[str]:
    if isinstance(node, ast.Import):
        return {a.name for a in node.names}
    base = node.module or ""
    if node.level:
        parts = package.split(".")[:len(package.split(".")) - node.level + 1]
        base = ".".join([*parts, base] if base else parts)
    return {base, *(f"{base}.{a.name}" for a in node.names)}


def test_import_antnav_stays_light_and_its_api_is_there():
    code = ("import sys, antnav; "
            "print(sorted(m for m in ('numpy', 'numba', 'zenoh', 'pymunk', 'antnav.world', "
            "'antnav.robot', 'antnav.pheromone') if m in sys.modules)); "
            "print(callable(antnav.run), antnav.Run.__name__, antnav.load_profile.__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["[]", "True Run load_profile"]


def test_a_bad_flag_is_one_error_line_naming_the_help_as_typed():
    for argv, prog in (([sys.executable, str(ROOT / "launch.py")], "python launch.py"),
                       ([sys.executable, "-m", "antnav.cli", "run"], "antnav run"),
                       ([sys.executable, "-m", "antnav.world"], "python -m antnav.world")):
        done = subprocess.run([*argv, "--seed", "x"], capture_output=True, text=True,
                              cwd=ROOT, timeout=60)
        assert done.returncode == 2
        assert done.stderr.splitlines() == [
            f"error: argument --seed: invalid int value: 'x' ({prog} --help lists the options)"]
    done = subprocess.run([sys.executable, "-m", "antnav.cli", "run", "--help"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.stdout.startswith("usage: antnav run ")


def test_no_two_modules_share_a_file_name():
    """A name means one thing: a reader who meets ``checkpoint.py`` or ``config.py`` knows
    which one (``__init__`` and ``__main__`` aside, which Python names)."""
    from collections import Counter

    names = Counter(p.name for folder in PACKAGES.values() for p in _files_of(folder)
                    if p.name not in ("__init__.py", "__main__.py"))
    assert not sorted(n for n, k in names.items() if k > 1)
