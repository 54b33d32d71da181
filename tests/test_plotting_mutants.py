"""What ``--plot`` draws, read back from the returned pages' matplotlib figures: panels
per component and unit, line labels, the shared time axis, the wrapping of many units
and the String note — the gaps a sampled mutation run found in :mod:`orchestrator.plotting`.

Style arguments (line widths, font sizes, colours, grid alpha) are not asserted: they
change how a figure looks, not what it shows (docs/testing.md lists them as such).
"""

from __future__ import annotations

from pathlib import Path

from orchestrator.master import ColumnInfo, RunInfo
from orchestrator.observers import Recorder
from orchestrator.plotting import NO_UNIT, PANELS_PER_ROW, not_plotted, panels, plot_results


def _recorder(columns: list[ColumnInfo], with_info: bool = True) -> Recorder:
    recorder = Recorder()
    info = RunInfo(0.0, 1.0, 0.5, "", "jacobi", columns=tuple(columns) if with_info else ())
    recorder.start([c.name for c in columns], info)
    for t in (0.0, 0.5, 1.0):
        recorder.record(t, [t * (i + 1) for i in range(len(columns))])
    if not with_info:
        recorder.info = None
    return recorder


def _visible(figure) -> list:  # type: ignore[no-untyped-def]
    return [axis for axis in figure.axes if axis.get_visible()]


def _axes(pages) -> list:  # type: ignore[no-untyped-def]
    """The visible axes of every page, in page order."""
    return [axis for page in pages for axis in _visible(page.figure)]


def test_columns_of_a_dotted_variable_name_keep_the_whole_variable_name(
        tmp_path: Path) -> None:
    columns = [ColumnInfo("arm.tip.force", "arm.tip", "force", "Real", "N"),
               ColumnInfo("arm.shaft.speed", "arm", "shaft.speed", "Real", "rad/s")]
    pages = plot_results(_recorder(columns), tmp_path / "p.png")
    drawn = {axis.get_title(loc="left"): [line.get_label() for line in axis.get_lines()]
             for axis in _axes(pages)}
    assert drawn == {"arm.tip [N]": ["force"], "arm [rad/s]": ["shaft.speed"]}


def test_without_column_information_names_come_from_the_column(tmp_path: Path) -> None:
    recorder = _recorder([ColumnInfo("motor.shaft.speed", "motor", "shaft.speed", "Real")],
                         with_info=False)
    assert panels(recorder) == {("motor", NO_UNIT): ["motor.shaft.speed"]}
    assert not_plotted(recorder) == []
    (page,) = plot_results(recorder, tmp_path / "p.png")
    (axis,) = _visible(page.figure)
    assert axis.get_title(loc="left") == f"motor ({NO_UNIT})"
    assert [line.get_label() for line in axis.get_lines()] == ["shaft.speed"]
    assert list(axis.get_lines()[0].get_ydata()) == [0.0, 0.5, 1.0]


def test_many_units_wrap_onto_rows_and_every_lowest_panel_shows_time(tmp_path: Path) -> None:
    units = [f"u{i}" for i in range(PANELS_PER_ROW + 1)]
    columns = [ColumnInfo(f"c.v{i}", "c", f"v{i}", "Real", u) for i, u in enumerate(units)]
    (page,) = plot_results(_recorder(columns), tmp_path / "p.png")
    figure = page.figure
    assert len(figure.axes) == 2 * PANELS_PER_ROW      # two rows of PANELS_PER_ROW
    assert len(_visible(figure)) == PANELS_PER_ROW + 1  # the rest hidden
    # The time axis under every panel with no panel below it: the first panel of the
    # top row has one below, the others stand above empty cells.
    labels = [axis.get_xlabel() for axis in _visible(figure)]
    assert labels == [""] + ["time [s]"] * PANELS_PER_ROW
    assert [axis.get_ylabel() for axis in _visible(figure)] == units


def test_one_panel_wide_when_each_component_has_one_unit(tmp_path: Path) -> None:
    columns = [ColumnInfo("a.x", "a", "x", "Real", "m"), ColumnInfo("b.y", "b", "y", "Real", "m")]
    pages = plot_results(_recorder(columns), tmp_path / "p.png")
    assert [len(page.figure.axes) for page in pages] == [1, 1]  # a page per component
    assert [a.get_title(loc="left") for a in _axes(pages)] == ["a [m]", "b [m]"]


def test_a_recorder_without_columns_gives_one_empty_panel(tmp_path: Path) -> None:
    (page,) = plot_results(_recorder([]), tmp_path / "p.png")
    assert len(page.figure.axes) == 1 and page.path == tmp_path / "p.png"
    assert (tmp_path / "p.png").stat().st_size > 0


def test_an_untyped_column_is_plotted_as_real(tmp_path: Path) -> None:
    recorder = _recorder([ColumnInfo("a.x", "a", "x", "Real", "m")])
    recorder.columns.append("a.extra")  # recorded, but without column information
    recorder.rows = [(*row, 1.0) for row in recorder.rows]
    assert not_plotted(recorder) == []
    assert panels(recorder) == {("a", "m"): ["a.x"], ("a", NO_UNIT): ["a.extra"]}


def test_more_than_eight_string_columns_are_counted_in_the_note(tmp_path: Path) -> None:
    strings = [ColumnInfo(f"s.t{i}", "s", f"t{i}", "String", None) for i in range(10)]
    recorder = _recorder([ColumnInfo("a.x", "a", "x", "Real", "m"), *strings])
    (page,) = plot_results(recorder, tmp_path / "p.png")  # s has no page: noted on a's
    (note,) = page.figure.texts
    text = " ".join(note.get_text().split())
    assert text == ("not plotted (String): s.t0, s.t1, s.t2, s.t3, s.t4, s.t5, s.t6, s.t7 "
                    "and 2 more")


def test_the_lowest_panels_show_their_time_tick_labels(tmp_path: Path) -> None:
    units = [f"u{i}" for i in range(PANELS_PER_ROW + 1)]
    columns = [ColumnInfo(f"c.v{i}", "c", f"v{i}", "Real", u) for i, u in enumerate(units)]
    (page,) = plot_results(_recorder(columns), tmp_path / "p.png")
    above, beside, *_ = page.figure.axes  # top row: a panel below the first, not the second
    below = page.figure.axes[PANELS_PER_ROW]
    for axis in (below, beside):
        assert all(tick.label1.get_visible() for tick in axis.xaxis.get_major_ticks())
    assert not any(tick.label1.get_visible() for tick in above.xaxis.get_major_ticks())


def test_a_folder_is_no_plot_file(tmp_path: Path) -> None:
    import pytest

    from orchestrator.errors import UsageError
    from orchestrator.plotting import check_plot_path

    folder = tmp_path / "figure.png"
    folder.mkdir()
    with pytest.raises(UsageError) as raised:
        check_plot_path(folder)
    assert str(raised.value) == f"--plot {folder}: is a folder, not a file"
