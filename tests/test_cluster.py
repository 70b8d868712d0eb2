"""Sweeps on a real Dask scheduler with workers started as processes on loopback (the ``dask``
commands): the same results as the local pool, field by field; a worker SIGKILLed mid-sweep
changes none of them; a worker with another antnav, one that cannot load antnav, and an
unreachable scheduler each stop the sweep with one line and a non-zero exit."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip(
    "distributed", reason="the cluster tests need dask.distributed: pip install -e '.[cluster]'")

from antnav.world.results import comparable  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# The `dask` command beside this Python (a venv's bin/, or the interpreter's scripts folder).
DASK = next((d for d in (Path(sys.executable).with_name("dask"),
                         Path(sysconfig.get_path("scripts")) / "dask") if d.exists()),
            Path(shutil.which("dask") or "dask"))
SCALE = "0.01"  # 1500, 400 and 500 ticks: 12 runs of a fraction of a second each
RUN_FILES = ("events.csv", "trails.csv", "pheromone_field.json")
# A Python that has dask but no antnav, as on a host where antnav was never installed.
BARE_PYTHON = [sys.executable, "-S"]
BARE_ENV = {"PYTHONPATH": sysconfig.get_paths()["purelib"]}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A scheduler and workers, each its own process group, all killed at the end."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs: dict[str, subprocess.Popen] = {}
        # The scheduler's Python sees dask but not antnav (-S: no .pth files, so not the
        # editable install): any Dask scheduler must do.
        self._start("scheduler", [*BARE_PYTHON, "-c", "from distributed.cli.dask_scheduler "
                                  "import main; main()", "--host", "127.0.0.1", "--port",
                                  str(self.port), "--dashboard-address", "127.0.0.1:0"],
                    BARE_ENV)
        deadline = time.monotonic() + 30
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, self.log("scheduler")
                time.sleep(0.1)
        self.client = distributed.Client(self.address, timeout=20, set_as_default=False)

    def _start(self, name: str, argv: list[str], env: dict | None = None) -> None:
        log = open(self.tmp / f"{name}.log", "w")
        self.procs[name] = subprocess.Popen(argv, cwd=self.tmp, stdout=log, stderr=log,
                                            start_new_session=True,
                                            env={**os.environ, **(env or {})})

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text()[-3000:]

    def add_worker(self, name: str, env: dict | None = None, python: list[str] | None = None
                   ) -> None:
        """``dask worker`` (``python``: the same worker program run by that interpreter)."""
        command = [str(DASK), "worker"] if python is None else [
            *python, "-c", "from distributed.cli.dask_worker import main; main()"]
        self._start(name, [*command, self.address, "--nthreads", "1", "--nworkers", "1",
                           "--name", name, "--host", "127.0.0.1", "--no-dashboard",
                           "--death-timeout", "30"], env)

    def wait_for(self, names: set[str], timeout: float = 60) -> None:
        deadline = time.monotonic() + timeout
        while self.names() != names:
            assert time.monotonic() < deadline, f"workers {self.names()}, wanted {names}"
            time.sleep(0.1)

    def names(self) -> set[str]:
        return {w["name"] for w in self.client.scheduler_info(n_workers=-1)["workers"].values()}

    def kill(self, name: str) -> None:
        proc = self.procs.pop(name)
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the nanny and its worker process
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)

    def close(self) -> None:
        try:
            self.client.close(timeout=5)
        except Exception:
            pass
        for name in list(self.procs)[::-1]:  # workers first, the scheduler last
            proc = self.procs.pop(name)
            try:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=10)
            except ProcessLookupError:
                pass
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    """A scheduler with workers w1 and w2, for the tests that kill nothing."""
    c = Cluster(tmp_path_factory.mktemp("two-workers"))
    try:
        c.add_worker("w1")
        c.add_worker("w2")
        c.wait_for({"w1", "w2"})
        yield c
    finally:
        c.close()


def reproduce(out: Path, *extra: str, scale: str = SCALE) -> list[str]:
    # --learning none: the learning test was most of these sweeps' time; on a worker it is
    # test_runs_with_the_learning_test_give_the_local_pools_results's subject.
    return [sys.executable, "-m", "antnav.experiments", "reproduce", "all", "--seeds", "2",
            "--scale", scale, "--learning", "none", "--out", str(out), *extra]


def run(argv: list[str], env: dict | None = None, timeout: float = 180):
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The reference: the same sweep on the local pool."""
    out = tmp_path_factory.mktemp("local")
    done = run(reproduce(out, "--jobs", "2"))
    assert done.returncode == 0, done.stderr
    return out


def assert_same_files(local: Path, other: Path) -> None:
    """A run's files but its summary: byte for byte, and the kept rule bases array by array
    (an .npz is a zip whose entries carry the time they were written)."""
    import numpy as np

    names = sorted(p.name for p in local.iterdir() if p.name != "summary.json")
    assert sorted(p.name for p in other.iterdir() if p.name != "summary.json") == names
    assert set(RUN_FILES) <= set(names) and "rules.npz" in names
    for name in names:
        if name.endswith(".npz"):
            with np.load(local / name) as a, np.load(other / name) as b:
                assert sorted(a.files) == sorted(b.files)
                for key in a.files:
                    assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), \
                        f"{local.name}/{name}[{key}]"
        else:
            assert (other / name).read_bytes() == (local / name).read_bytes(), \
                f"{local.name}/{name}"


def assert_same_runs(local: Path, other: Path) -> None:
    """Every run's summary (its comparable part), events, trails and final field, and the
    report's tables and figures, field by field."""
    runs = sorted(p.parent.relative_to(local) for p in local.glob("runs/*/*/summary.json"))
    assert len(runs) == 12
    assert sorted(p.parent.relative_to(other) for p in other.glob("runs/*/*/summary.json")) \
        == runs
    for run_dir in runs:
        ours = comparable(json.loads((local / run_dir / "summary.json").read_text()))
        theirs = comparable(json.loads((other / run_dir / "summary.json").read_text()))
        assert ours.keys() == theirs.keys()
        for key in ours:
            assert theirs[key] == ours[key], f"{run_dir}: summary field {key}"
        assert_same_files(local / run_dir, other / run_dir)

    def tables(report: Path) -> list[str]:  # all but the line with the sweep's own timing
        return [line for line in report.read_text().splitlines()
                if not line.startswith("This experiment ran")]

    assert tables(other / "report.md") == tables(local / "report.md")
    figures = sorted(p.name for p in local.glob("*.png"))
    # Per table: the field, the mean distance and the learning curves (no learning test).
    assert len(figures) == 9
    for name in figures:
        assert (other / name).read_bytes() == (local / name).read_bytes(), name


def test_a_sweep_on_the_cluster_gives_the_local_pools_results(two_workers, local, tmp_path):
    cluster = two_workers
    out = tmp_path / "cluster"
    done = run(reproduce(out, "--cluster", cluster.address))
    assert done.returncode == 0, done.stderr
    assert_same_runs(local, out)
    # --learning none: no run was tested, and the report says so rather than staying silent.
    assert not list(out.glob("runs/*/*/learning.json"))
    assert (out / "report.md").read_text().count("Not run (reproduce --learning none)") == 3
    lines = done.stderr.splitlines()
    assert any(line.startswith(f"cluster: {cluster.address}, 2 workers, 2 threads; dashboard "
                               "http://127.0.0.1:") for line in lines), done.stderr
    progress = [line for line in lines if line.startswith("[")]
    assert len(progress) == 12 and progress[-1].startswith("[ 12/12]")
    assert "runs/min" in progress[-1] and "to go" in progress[-1]
    # Both workers took runs; a restarted client with the same OUT redoes none.
    timing = json.loads((out / "timing.json").read_text())
    assert timing["cluster"] == cluster.address and timing["ran"] == 12
    assert len(cluster.client.run(os.getpid)) == 2
    again = run(reproduce(out, "--cluster", cluster.address))
    assert again.returncode == 0, again.stderr
    assert "resuming: 12 of 12 runs already done" in again.stderr
    assert json.loads((out / "timing.json").read_text())["ran"] == 0


def test_runs_with_the_learning_test_give_the_local_pools_results(two_workers, tmp_path):
    """Calibration's runs carry the learning test of their rule bases, with a cache of its
    baselines: on a worker both happen in the worker's own folders (antnav.sweep, as
    calibrate calls it)."""
    import antnav

    results = {}
    for where in ("local", "cluster"):
        results[where] = antnav.sweep(
            ["table3", "table4"], seeds=1, arms=["off"], scale=0.002, learning="final",
            out=tmp_path / where, learning_cache=tmp_path / where / "learning-cache", jobs=2,
            cluster=two_workers.address if where == "cluster" else None, progress=None)
    local, remote = results["local"], results["cluster"]
    assert [r.label for r in local] == [r.label for r in remote] and len(local) == 2
    for a, b in zip(local.runs, remote.runs):
        assert comparable(a.summary) == comparable(b.summary)
        assert json.loads((b.out / "learning.json").read_text())["final"]["random"] >= 0
        assert_same_files(a.out, b.out)  # learning.json among them
    assert remote.timing["cluster"] == two_workers.address
    # The worker's cache is its own: nothing was written to the client's.
    assert not (tmp_path / "cluster" / "learning-cache").exists()


def test_a_worker_killed_mid_sweep_loses_and_changes_no_result(cluster, local, tmp_path):
    cluster.add_worker("victim")
    cluster.add_worker("survivor")
    cluster.wait_for({"victim", "survivor"})
    victim = next(a for a, w in cluster.client.scheduler_info(n_workers=-1)["workers"].items()
                  if w["name"] == "victim")
    out = tmp_path / "cluster"
    sweep = subprocess.Popen(reproduce(out, "--cluster", cluster.address), cwd=ROOT,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not cluster.client.processing(workers=[victim]).get(victim):
            assert sweep.poll() is None and time.monotonic() < deadline, "no run reached it"
            time.sleep(0.02)
        cluster.kill("victim")  # with a run in hand
        _, stderr = sweep.communicate(timeout=120)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
    assert sweep.returncode == 0, stderr
    assert "FAILED" not in stderr
    assert len(list(out.glob("runs/*/*/summary.json"))) == 12
    assert cluster.names() == {"survivor"}
    assert_same_runs(local, out)


def test_a_scheduler_lost_mid_sweep_is_one_line_and_keeps_the_finished_runs(cluster,
                                                                            tmp_path):
    from antnav.experiments.runner import is_done
    from antnav.experiments.sweep import plan_sweep

    cluster.add_worker("w1")
    cluster.wait_for({"w1"})
    out = tmp_path / "out"
    # The client tries to reconnect for dask's connect timeout, then gives the runs up.
    # Runs of about a second: most are still to do when the scheduler goes.
    sweep = subprocess.Popen(reproduce(out, "--cluster", cluster.address, scale="0.04"),
                             cwd=ROOT,
                             stderr=subprocess.PIPE, text=True, start_new_session=True,
                             env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "5s"})
    try:
        for line in sweep.stderr:
            if line.startswith("[  1/12]"):
                cluster.client.close()
                cluster.kill("scheduler")
                break
        stderr = sweep.stderr.read()
        sweep.wait(timeout=120)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
    assert sweep.returncode == 2, stderr
    errors = [line for line in stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and f"the scheduler {cluster.address} dropped the runs" in errors[0]
    assert "Traceback" not in stderr and "(the same command resumes)" in errors[0]
    assert "distributed.client ERROR" in (out / "logs" / "cluster.log").read_text()  # dask's
    finished = [s for s in plan_sweep(seeds=2, scale=0.04, out=out) if is_done(s)]
    assert 1 <= len(finished) < 12
    assert len(finished) == len(list(out.glob("runs/*/*/summary.json")))


def test_a_run_that_fails_on_a_worker_fails_as_on_the_local_pool(two_workers, tmp_path):
    import io

    from antnav.base.settings import load_profile
    from antnav.experiments.runner import RunSpec
    from antnav.experiments.sweep import run_sweep

    cluster = two_workers
    # A spec no plan would make: its scenario does not exist where the run loads it.
    bad = RunSpec("t", "no-such-arena", 1, 5, 1, False, tmp_path / "bad", load_profile("default"))
    failed = {}
    for where in ("local", "cluster"):
        address = cluster.address if where == "cluster" else None
        timing = run_sweep([bad], jobs=1, progress=io.StringIO(), keep_going=True,
                           cluster=address).timing
        failed[where] = timing["failed"]
        with pytest.raises(Exception) as raised:
            run_sweep([bad], jobs=1, progress=io.StringIO(), cluster=address)
        failed[where + " raised"] = f"{type(raised.value).__name__}: {raised.value}"
    assert failed["local"] == failed["cluster"] and "no-such-arena" in failed["local"][bad.label]
    assert failed["local raised"] == failed["cluster raised"] == failed["local"][bad.label]
    assert not (tmp_path / "bad").exists()


def copy_of_the_source(dest: Path) -> Path:
    for package in ("antnav", "world", "robot", "pheromone"):
        shutil.copytree(ROOT / package, dest / package,
                        ignore=shutil.ignore_patterns("__pycache__", "*.png"))
    return dest


def test_a_worker_with_another_antnav_or_none_stops_the_sweep_with_one_line(cluster,
                                                                              tmp_path):
    other = copy_of_the_source(tmp_path / "other")
    runner = other / "antnav" / "experiments" / "runner.py"
    runner.write_text(runner.read_text() + "\n# another commit\n")
    cluster.add_worker("other", env={"PYTHONPATH": str(other)})
    cluster.wait_for({"other"})
    out = tmp_path / "out"
    done = run(reproduce(out, "--cluster", cluster.address))
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "worker tcp://127.0.0.1:" in errors[0]
    assert "another antnav source" in errors[0] and "Traceback" not in done.stderr
    assert not list(out.glob("runs/*/*/summary.json"))  # nothing ran, nothing half-written
    cluster.kill("other")
    cluster.wait_for(set())

    # A worker without antnav.
    cluster.add_worker("bare", env=BARE_ENV, python=BARE_PYTHON)
    cluster.wait_for({"bare"})
    done = run(reproduce(out, "--cluster", cluster.address))
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "cannot load antnav" in errors[0], done.stderr
    assert "No module named 'antnav'" in errors[0]
    assert "Traceback" not in done.stderr
    assert not list(out.glob("runs/*/*/summary.json"))


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    started = time.monotonic()
    done = run(reproduce(tmp_path / "out", "--cluster", address),
               env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}, timeout=60)
    assert done.returncode == 2
    assert time.monotonic() - started < 30
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: --cluster {address}: no Dask "
                                                     "scheduler answers there")
    assert "Traceback" not in done.stderr
