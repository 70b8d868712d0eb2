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


def test_only_the_components_and_antnav_are_installed_as_top_level_names():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    setuptools = project["tool"]["setuptools"]
    assert "py-modules" not in setuptools  # launch.py is a script, not the module "launch"
    assert sorted(setuptools["packages"]["find"]["include"]) == \
        ["antnav*", "pheromone*", "robot*", "world*"]
    assert project["project"]["scripts"] == {"antnav": "antnav.cli:main"}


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


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_the_brain_imports_neither_the_world_nor_the_store_nor_the_programs():
    for path in (ROOT / "robot").glob("*.py"):
        for name in _imports(path):
            top = name.split(".")[0]
            assert top not in ("world", "pheromone"), f"{path.name} imports {name}"
            assert not name.startswith(("antnav.launcher", "antnav.experiments",
                                        "antnav.viewer", "antnav.bridge",
                                        "antnav.ros2")), \
                f"{path.name} imports {name}"


# The top-level modules of antnav that are programs, not the shared base: they assemble the
# components (runconfig: a profile as the components' configs; api: antnav.run) or run them
# (cli: the antnav command, which imports each subcommand's module when it runs).
PROGRAM_MODULES = {"api", "cli", "runconfig"}
COMPONENTS = ("world", "robot", "pheromone")
PROGRAMS = ("antnav.launcher", "antnav.experiments", "antnav.viewer", "antnav.bridge",
            "antnav.ros2", *(f"antnav.{m}" for m in PROGRAM_MODULES))


def _every_import(path: Path, package: str) -> set[str]:
    """Every module ``path`` imports, at any depth of its code (a lazy import in a function
    is an arrow too), relative imports resolved against ``package``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names |= _every_import_of(node, package)
    return names


def test_no_base_module_imports_a_component_or_a_program():
    base = [p for p in sorted((ROOT / "antnav").glob("*.py")) if p.stem not in PROGRAM_MODULES]
    assert {p.stem for p in base} >= {"protocol", "protocol_docs", "transport", "console",
                                      "security", "profiles", "configs", "router", "jit"}
    for path in base:
        for name in _every_import(path, "antnav"):
            assert name.split(".")[0] not in COMPONENTS, f"antnav/{path.name} imports {name}"
            assert not any(name == p or name.startswith(p + ".") for p in PROGRAMS), \
                f"antnav/{path.name} imports {name}"


def _module_level_imports(path: Path, package: str, known: set[str]) -> set[str]:
    """What importing ``path`` imports at once: the import statements of its module level
    (those under ``if TYPE_CHECKING`` never run), as modules of ``known``."""
    names = set()
    nodes = [n for n in ast.parse(path.read_text()).body if not isinstance(n, ast.If)]
    for node in nodes:
        for inner in ast.walk(node):
            if isinstance(inner, ast.Import | ast.ImportFrom) and not isinstance(
                    node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names |= _every_import_of(inner, package)
    return {n for n in names if n in known}


def _every_import_of(node: ast.Import | ast.ImportFrom, package: str) -> set[str]:
    if isinstance(node, ast.Import):
        return {a.name for a in node.names}
    base = node.module or ""
    if node.level:
        parts = package.split(".")[:len(package.split(".")) - node.level + 1]
        base = ".".join([*parts, base] if base else parts)
    return {base, *(f"{base}.{a.name}" for a in node.names)}


def test_no_import_cycle_among_the_project_modules():
    modules: dict[str, tuple[Path, str]] = {}
    for top in ("antnav", *COMPONENTS):
        for path in (ROOT / top).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            name = ".".join(parts)
            modules[name] = (path, name if path.name == "__init__.py" else name.rpartition(".")[0])
    known = set(modules)
    graph = {m: _module_level_imports(p, pkg, known) for m, (p, pkg) in modules.items()}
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


def test_import_antnav_stays_light_and_its_api_is_there():
    code = ("import sys, antnav; "
            "print(sorted(m for m in ('numpy', 'numba', 'zenoh', 'pymunk', 'world', 'robot', "
            "'pheromone') if m in sys.modules)); "
            "print(callable(antnav.run), antnav.Run.__name__, antnav.load_profile.__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["[]", "True Run load_profile"]


def test_no_component_imports_another_or_a_program():
    for component in COMPONENTS:
        for path in sorted((ROOT / component).rglob("*.py")):
            package = ".".join(path.relative_to(ROOT).parent.parts)
            for name in _every_import(path, package):
                top = name.split(".")[0]
                where = f"{path.relative_to(ROOT)} imports {name}"
                assert top not in COMPONENTS or top == component, where
                assert not any(name == p or name.startswith(p + ".") for p in PROGRAMS), where
