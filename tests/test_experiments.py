"""A tiny experiment end to end: runs, resume, report numbers against the runs' summaries."""

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from antnav.base.settings import load_profile
from antnav.experiments.paper import COLUMNS, TABLES
from antnav.experiments.stats import compare, verdict

ROOT = Path(__file__).resolve().parents[1]


def reproduce(out: Path, *extra: str) -> subprocess.CompletedProcess:
    # --learning final: the learning test's rows in the report and in compare, at a third of
    # the default's cost (every kept rule base); the default's own plumbing is checked below.
    return subprocess.run([sys.executable, "-m", "antnav.experiments", "reproduce", "all",
                           "--seeds", "2", "--scale", "0.005", "--jobs", "2", "--learning",
                           "final", "--out", str(out), *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def report_rows(report: str, title: str) -> dict:
    """{(arm, seed or 'mean'): [cells...]} of one table's section."""
    section = report.split(f"## {title}")[1].split("\n## ")[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip().strip("*") for c in line.strip().strip("|").split("|")]
        if len(cells) == len(COLUMNS) + 2 and cells[0] in ("on", "off"):
            rows[(cells[0], int(cells[1]))] = cells[2:]
        elif len(cells) == len(COLUMNS) + 2 and cells[0] in ("on mean", "off mean"):
            rows[(cells[0].split()[0], "mean")] = cells[2:]
    return rows


def number(cell: str) -> float | None:
    return None if cell == "—" else float(cell)


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiment")
    done = reproduce(out)
    assert done.returncode == 0, done.stderr
    return out, done


def test_every_run_is_on_disk_and_the_report_matches_them(experiment):
    out, _ = experiment
    report = (out / "report.md").read_text()
    for name, table in TABLES.items():
        rows = report_rows(report, table.title)
        assert len(rows) == 6  # two seeds and a mean for each arm
        for arm in ("on", "off"):
            totals = []
            for seed in (1, 2):
                summary = json.loads((out / "runs" / name / f"{arm}-seed{seed:02d}" /
                                      "summary.json").read_text())
                assert summary["scenario"] == table.scenario
                assert summary["ticks"] == round(table.ticks * 0.005)
                assert summary["pheromone"] is (arm == "on")
                assert summary["profile"] == load_profile("default").record()
                totals.append(summary["totals"])
                for column, cell in zip(COLUMNS, rows[(arm, seed)]):
                    value = summary["totals"][column]
                    assert number(cell) == (None if value is None else pytest.approx(value,
                                                                                      abs=0.01))
            for column, cell in zip(COLUMNS, rows[(arm, "mean")]):
                values = [t[column] for t in totals if t[column] is not None]
                expected = sum(values) / len(values) if values else None
                assert number(cell) == (None if expected is None else pytest.approx(expected,
                                                                                    abs=0.01))
        for figure in (f"{name}_field.png", f"{name}_distance.png", f"{name}_curves.png"):
            assert (out / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({name}_field.png)" in report
    assert "Mann–Whitney" in report and "verdict" in report
    assert "Profile **default** (built-in default" in report
    assert report.count("### Learning curves") == 3 and "24,000 iterations" in report
    # The final rule bases' learning test per table; no figure against the tick without
    # --learning all.
    assert report.count("### The learning test") == 3 and "Not run" not in report
    assert len(list(out.glob("runs/*/*/learning.json"))) == 12
    assert not list(out.glob("*_learning.png"))


def test_an_experiment_resumes_without_redoing_finished_runs(experiment):
    out, _ = experiment
    summary = out / "runs" / "table4" / "on-seed01" / "summary.json"
    before = summary.stat().st_mtime_ns
    redo = out / "runs" / "table3" / "off-seed02" / "summary.json"
    redo.unlink()  # as if interrupted before this run finished
    again = reproduce(out)
    assert again.returncode == 0, again.stderr
    assert "resuming: 11 of 12 runs already done" in again.stderr
    assert summary.stat().st_mtime_ns == before
    assert redo.exists()
    assert re.search(r"table3 off seed 2", again.stderr)


def test_paper_numbers_and_verdicts():
    assert TABLES["table2"].increment("captures") == pytest.approx(35.94, abs=0.01)
    assert TABLES["table4"].increment("collisions") == 0.0
    # The paper prints +307.84 % for Table 3's intact trails; its means give +207.84 %.
    assert TABLES["table3"].increment("intact_trails") == pytest.approx(207.84, abs=0.01)
    same = compare([10, 11, 12, 13, 14], [1, 2, 3, 4, 5])
    assert same.p < 0.05 and same.increment == pytest.approx(300.0)
    assert verdict(same.increment, 35.9, same.p).startswith("same direction")
    assert "OPPOSITE" in verdict(-same.increment, 35.9, same.p)
    flat = compare([3, 3], [3, 3])
    assert flat.p == 1.0 and flat.increment == 0.0


def test_bad_arguments_exit_non_zero():
    done = subprocess.run([sys.executable, "-m", "antnav.experiments", "reproduce", "table9"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "table9" in done.stderr


def test_compare_puts_finished_experiments_side_by_side(experiment, tmp_path):
    out, _ = experiment
    done = subprocess.run([sys.executable, "-m", "antnav.experiments", "compare", str(out),
                           str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    row = next(line for line in lines if line.startswith("| 4 (`fig6b`) | Capture |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    on, off = ([json.loads((out / "runs" / "table4" / f"{arm}-seed{s:02d}" / "summary.json")
                           .read_text())["totals"]["captures"] for s in (1, 2)]
               for arm in ("on", "off"))
    c = compare(on, off)
    assert cells[2] == "+67.2 %"  # the paper's increment
    assert cells[3].startswith(f"{c.off.mean:.1f} → {c.on.mean:.1f}") and cells[3] == cells[5]
    assert cells[4] == cells[6] == (f"{c.p:.2g}" if c.p < 0.001 else f"{c.p:.3f}")
    held = next(line for line in lines if line.startswith("| headline effects"))
    assert re.fullmatch(r"\| headline effects .* \| [0-5] \| [0-5] \|", held)
    assert any(line.startswith("| learning test, pheromone off") for line in lines)
    missing = subprocess.run([sys.executable, "-m", "antnav.experiments", "compare",
                              str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                             timeout=120)
    assert missing.returncode == 2 and missing.stderr.startswith("error: ")
    assert len(missing.stderr.strip().splitlines()) == 1


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_a_sweep_killed_with_sigterm_takes_its_pool_workers_with_it(tmp_path):
    sweep = subprocess.Popen([sys.executable, "-m", "antnav.experiments", "reproduce", "table2",
                              "--seeds", "2", "--scale", "0.2", "--jobs", "2", "--out",
                              str(tmp_path)], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.2)
            workers = _children(sweep.pid)
        assert len(workers) >= 2, "the pool never started"
        time.sleep(1.0)  # the workers are past their initializer and inside a run
        sweep.send_signal(signal.SIGTERM)
        sweep.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists()
                                                  for w in workers):
            time.sleep(0.2)
        alive = [w for w in workers if Path(f"/proc/{w}").exists()
                 and "antnav.experiments.worker" in Path(f"/proc/{w}/cmdline").read_text(
                     errors="replace")]
        assert not alive, f"pool workers still running after the sweep ended: {alive}"
    finally:
        if sweep.poll() is None:
            sweep.kill()
        for w in workers:  # what a failure would leave behind
            with contextlib.suppress(ProcessLookupError):
                os.kill(w, signal.SIGKILL)


def test_reproduce_runs_the_whole_learning_test_unless_told_otherwise():
    from antnav.experiments.__main__ import parse_args

    assert parse_args(["reproduce", "all"]).learning == "all"
    assert parse_args(["reproduce", "all", "--learning", "none"]).learning == "none"
    with pytest.raises(SystemExit):
        parse_args(["reproduce", "all", "--learning", "some"])


def test_the_whole_learning_test_puts_its_figure_in_the_report(experiment, tmp_path):
    """What --learning all adds to final: every kept rule base tested, and the figure of the
    test's captures against the tick (on table4's runs alone, copied)."""
    import shutil

    from antnav.experiments.learning import examine_run
    from antnav.experiments.report import write_report
    from antnav.experiments.runner import plan

    out, _ = experiment
    shutil.copytree(out / "runs" / "table4", tmp_path / "runs" / "table4")
    profile = load_profile("default")
    specs = plan(["table4"], seeds=2, scale=0.005, out=tmp_path, profile=profile,
                 learning="all")
    # One run's every rule base makes the figure; the others' final ones fill the table.
    assert len(examine_run(specs[0].out, cache=tmp_path / "cache").learnt) > 1
    for spec in specs[1:]:
        examine_run(spec.out, final_only=True, cache=tmp_path / "cache")
    report = write_report(tmp_path, specs, 0.005, None, profile).read_text()
    assert "(table4_learning.png)" in report
    assert (tmp_path / "table4_learning.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
