"""The wheel is the whole package: built from the checkout, installed into a fresh virtual
environment and run from a folder outside the checkout, an in-process run, a distributed run
and a small ``reproduce`` work, and every data file the code reads is there."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
import zipfile
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


# What a build must not see: a checkout's own build/ can hold modules deleted since, which
# setuptools would put in the wheel again.
NOT_SOURCE = shutil.ignore_patterns(".git", "build", "runs", "*.egg-info", "__pycache__",
                                    ".*_cache", ".hypothesis", ".venv")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    source = tmp_path_factory.mktemp("source") / "antnav"
    shutil.copytree(ROOT, source, symlinks=True, ignore=NOT_SOURCE)
    out = tmp_path_factory.mktemp("wheel")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(out), str(source)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (built,) = out.glob("antnav-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A fresh environment with the wheel in it. Its dependencies come from this one's
    site-packages (--system-site-packages: no downloads), the wheel's antnav before any
    other; the run starts in an empty folder, far from the checkout."""
    env_dir = tmp_path_factory.mktemp("venv")
    venv.create(env_dir, system_site_packages=True, with_pip=False, symlinks=True)
    python = env_dir / "bin" / "python"
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                           "--no-deps", "-q", str(wheel)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["NUMBA_CACHE_DIR"] = str(env_dir / "numba-cache")
    return python, env


def _run(installed, *args: str, cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    python, env = installed
    return subprocess.run([str(python), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_the_wheel_holds_every_module_and_data_file_once(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    repeated = [n for n, k in Counter(names).items() if k > 1]
    assert not repeated
    files = set(names)
    expected = {p.relative_to(ROOT).as_posix() for p in (ROOT / "antnav").rglob("*")
                if p.is_file() and "__pycache__" not in p.parts}
    for component in ("world", "robot", "pheromone"):  # linked into antnav/ (test_layout)
        expected |= {f"antnav/{component}/{p.relative_to(ROOT / component).as_posix()}"
                     for p in (ROOT / component).rglob("*")
                     if p.is_file() and "__pycache__" not in p.parts}
    missing = sorted(expected - files)
    assert not missing, missing
    stray = sorted(n for n in files - expected if n.startswith("antnav/"))
    assert not stray, stray  # nothing the source does not hold (a stale build's modules)
    assert "antnav/experiments/variants/fig6a-learnable.toml" in files
    assert "antnav/py.typed" in files


def test_the_installed_package_is_the_wheels_and_finds_its_data(installed, tmp_path):
    code = ("import antnav, antnav.world.sim, pathlib\n"
            "from antnav.experiments.calibrate import load_variants\n"
            "from antnav.base.settings import load_profile\n"
            "import antnav.experiments as e\n"
            "variants = pathlib.Path(e.__file__).parent / 'variants'\n"
            "for f in sorted(variants.glob('*.toml')):\n"
            "    load_variants(f, load_profile('default'))\n"
            "print(antnav.__file__)\n"
            "print(antnav.world.sim.__file__)\n")
    done = _run(installed, "-c", code, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    venv_dir = installed[0].parent.parent
    for line in done.stdout.splitlines():
        assert Path(line).is_relative_to(venv_dir), line


@pytest.mark.parametrize("mode", ["--inprocess", "--distributed"])
def test_a_short_run_works_from_the_installed_wheel(installed, tmp_path, mode):
    args = ["-m", "antnav.cli", "run", "--robots", "2", "--ticks", "60", "--scenario", "fig6b",
            "--seed", "300", "--out", str(tmp_path / "run")]
    done = _run(installed, *args, *([mode] if mode == "--inprocess" else []), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "run" / "summary.json").is_file()
    assert (tmp_path / "run" / "pheromone.png").is_file()


def test_reproduce_at_a_small_scale_works_from_the_installed_wheel(installed, tmp_path):
    done = _run(installed, "-m", "antnav.experiments", "reproduce", "table4", "--seeds", "2",
                "--scale", "0.002", "--jobs", "2", "--learning", "none",
                "--out", str(tmp_path / "exp"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "exp" / "report.md").is_file()
