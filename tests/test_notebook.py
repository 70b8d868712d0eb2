"""antnav in a notebook: runs and tables show as HTML with a short head, the field as a
picture, plot() gives a Figure (on an ax of yours), progress is a display rewritten in
place inside a Jupyter kernel, and every public name of the API has a docstring."""

from __future__ import annotations

import importlib.metadata
import inspect
import io
import sys
import types

import pytest

import antnav
from antnav.launcher import progress as progress_module
from antnav.tables import Table


@pytest.fixture(scope="module")
def run():
    return antnav.run(scenario="fig6b", robots=3, ticks=300, seed=300, progress=False)


def test_a_table_shows_a_short_head_and_how_many_rows_are_left():
    table = Table.from_rows(["n", "name"], [[i, f"<r{i}>"] for i in range(25)])
    page = table._repr_html_()
    assert page.count("<tr>") == 1 + 10  # the header and ten rows
    assert "&lt;r9&gt;" in page and "r10" not in page  # escaped, and cut at ten
    assert "15 more rows (25 in all)" in page
    text = repr(table)
    assert text.splitlines()[0] == "Table(25 rows: n, name)"
    assert len(text.splitlines()) == 1 + 1 + 5 + 1 and "20 more rows" in text
    assert Table.from_rows(["n"], [[1]]).html().count("<tr>") == 2
    assert "(no rows)" in Table.from_rows(["n"], []).html()


def test_a_run_shows_what_was_run_its_totals_and_its_robots(run):
    page = run._repr_html_()
    assert "antnav.Run" in page and "fig6b" in page and "300 of 300" in page
    assert f"<td style='text-align:left'>{run.totals['collisions']}</td>" in page
    assert page.count("<tr>") >= 1 + 3  # the robots' table: a header and 3 rows
    assert run.robots._repr_html_().count("<tr>") == 4


def test_the_field_shows_as_a_picture(run):
    png = run.field._repr_png_()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 2000


def test_plot_gives_the_figure_draws_on_a_given_ax_and_writes_a_path(run, tmp_path):
    from matplotlib.figure import Figure

    fig = run.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    assert fig.axes[0].get_title() == "fig6b: final pheromone field"
    assert len(fig.axes[0].images) == 1 and len(fig.axes[0].patches) > 3  # obstacles, targets
    mine = Figure()
    left, right = mine.subplots(1, 2)
    assert run.plot(ax=right, title="on") is mine
    assert right.get_title() == "on" and len(right.images) == 1 and not left.images
    path = tmp_path / "deep" / "field.png"
    assert isinstance(run.plot(path), Figure)
    assert path.read_bytes().startswith(b"\x89PNG")
    assert not list(tmp_path.glob("*.png"))  # no path, no file
    # Made without pyplot, the figure shows itself: a cell ending in run.plot() is a picture.
    assert fig._repr_png_().startswith(b"\x89PNG")


def test_the_version_is_the_installed_one():
    assert antnav.__version__ == importlib.metadata.version("antnav")
    assert "__version__" in dir(antnav)


class FakeKernel:
    """What of IPython a Jupyter kernel offers the progress: get_ipython() with a kernel,
    display(..., display_id=True) giving a handle to update."""

    def __init__(self, monkeypatch) -> None:
        self.displays: list[list[str]] = []
        ipython = types.ModuleType("IPython")
        ipython.get_ipython = lambda: types.SimpleNamespace(kernel=object())
        display = types.ModuleType("IPython.display")

        class HTML:
            def __init__(self, data: str) -> None:
                self.data = data

        kernel = self

        class Handle:
            def __init__(self, shown: list[str]) -> None:
                self.shown = shown

            def update(self, obj) -> None:
                self.shown.append(obj.data)

        def show(obj, display_id=False):
            kernel.displays.append([obj.data])
            return Handle(kernel.displays[-1])

        display.HTML, display.display = HTML, show
        ipython.display = display
        monkeypatch.setitem(sys.modules, "IPython", ipython)
        monkeypatch.setitem(sys.modules, "IPython.display", display)


def test_progress_in_a_notebook_is_one_display_rewritten(monkeypatch):
    kernel = FakeKernel(monkeypatch)
    monkeypatch.setattr(progress_module.time, "monotonic", iter(range(0, 1000, 1)).__next__)
    antnav.run(scenario="fig6b", robots=2, ticks=200, seed=300, progress=True)
    assert len(kernel.displays) == 1  # one display, updated in place
    shown = kernel.displays[0]
    assert len(shown) >= 3
    assert "<progress value='200' max='200'" in shown[-1] and "tick 200/200 100%" in shown[-1]


def test_a_sweep_s_progress_in_a_notebook_is_one_line_rewritten(monkeypatch, tmp_path,
                                                                capsys):
    kernel = FakeKernel(monkeypatch)
    antnav.sweep(scenarios=["fig6b"], seeds=[300, 301], arms="off", robots=2, ticks=40,
                 jobs=1, out=tmp_path, progress=True)
    assert len(kernel.displays) == 1
    lines = kernel.displays[0]
    assert [line[:31] for line in lines[1:]] == ["<code>[  1/2] fig6b off seed 30",
                                                 "<code>[  2/2] fig6b off seed 30"]
    assert "0 left" in lines[-1]
    assert capsys.readouterr().err == ""  # nothing appended
    antnav.sweep(scenarios=["fig6b"], seeds=[300, 301], arms="off", robots=2, ticks=40,
                 jobs=1, out=tmp_path)
    assert kernel.displays[1][-1] == "<code>resuming: 2 of 2 runs already done</code>"
    assert capsys.readouterr().err == "resuming: 2 of 2 runs already done\n"  # it stays


def test_progress_outside_a_notebook_stays_the_line(monkeypatch):
    stream = io.StringIO()
    assert isinstance(progress_module.progress_for(True, 10, stream), progress_module.Progress)
    FakeKernel(monkeypatch)
    assert isinstance(progress_module.progress_for(True, 10, stream), progress_module.Notebook)
    calls = []
    shown = progress_module.progress_for(lambda *a: calls.append(a), 10, stream)
    shown.update(5, 1.0, {"captures": 1})
    assert calls == [(5, 10, {"captures": 1})]

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert isinstance(progress_module.progress_for(True, 10, Terminal()),
                      progress_module.Progress)


def test_in_a_real_kernel_progress_updates_and_results_show_as_html_and_pictures(tmp_path):
    nbclient = pytest.importorskip("nbclient", reason="pip install nbclient ipykernel")
    pytest.importorskip("ipykernel", reason="pip install ipykernel")
    import nbformat

    cells = ["import antnav\n"
             "run = antnav.run(scenario='fig6b', robots=2, ticks=1000, seed=300, progress=True)",
             "run", "run.field", "run.plot()",
             f"antnav.sweep(scenarios=['fig6b'], seeds=[300], arms='off', robots=2, ticks=40, "
             f"jobs=1, out={str(tmp_path / 'sweep')!r})"]
    book = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    nbclient.NotebookClient(book, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [[o for o in cell.outputs if o.output_type != "stream"] for cell in book.cells]
    [bar] = outputs[0]  # one display, rewritten in place: it ends at the run's last tick
    assert bar.output_type == "display_data" and "tick 1000/1000 100%" in bar.data["text/html"]
    assert "<progress value='1000' max='1000'" in bar.data["text/html"]
    assert "antnav.Run" in outputs[1][0].data["text/html"]
    assert "image/png" in outputs[2][0].data and "image/png" in outputs[3][0].data
    line, table = outputs[4]  # the sweep's progress, one line rewritten; then its table
    assert line.data["text/html"].startswith("<code>[  1/1] fig6b off seed 300")
    assert table.data["text/html"].startswith(
        "<div><strong>SweepResult: 1 run of fig6b, 1 seed, 1 ran")
    assert not [o for o in book.cells[4].outputs if o.output_type == "stream"]


def _public_members(obj) -> list[tuple[str, object]]:
    """A class's public methods and properties, its own and those of antnav's classes it
    inherits from (not object's, numpy's or the dataclass machinery's)."""
    found = {}
    for klass in reversed(obj.__mro__):
        if not (klass.__module__ or "").startswith("antnav"):
            continue
        for name, member in vars(klass).items():
            if name.startswith("_"):
                continue
            if isinstance(member, staticmethod | classmethod):
                member = member.__func__
            if inspect.isfunction(member) or isinstance(member, property):
                found[name] = member
    return sorted(found.items())


def _api():
    from antnav.experiments.sweep_table import RunResult

    names = [(name, getattr(antnav, name)) for name in antnav.__all__]
    return names + [("RunResult", RunResult)]


def _own_doc(obj) -> str:
    doc = obj.__doc__ or ""
    if inspect.isclass(obj) and doc.startswith(f"{obj.__name__}("):
        return ""  # what dataclasses write when a class has none
    return doc.strip()


def test_every_public_name_of_the_api_has_a_docstring():
    missing = []
    for name, obj in _api():
        if not _own_doc(obj):
            missing.append(name)
        if inspect.isclass(obj):
            missing += [f"{name}.{m}" for m, member in _public_members(obj)
                        if not (member.__doc__ or "").strip()]
    assert missing == []
    assert len(_api()) > 10 and len(_public_members(antnav.Run)) > 5
