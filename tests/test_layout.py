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
                                        "antnav.viewer", "antnav.bridge")), \
                f"{path.name} imports {name}"
