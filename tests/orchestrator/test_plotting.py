"""``--plot`` people can read: panels split by magnitude, the limits the FMUs declare
drawn at their values in the run, a page per component within 1600 pixels, the files
printed and recorded; and the study figures' styles, one per plan.

The magnitudes and limits are worked out by hand: a joint angle of 1.57 rad and a
tracking error of 2e-6 rad are 7.85e5 apart (> MAGNITUDE_FACTOR = 10); a supply of
U_max = 17.5 V bounds U_applied at +-17.5 V. The end-to-end tests run the CoSummary test
FMU (tests/support/fmus/CoSummary.py: ramp = slope*t, dip = -slope*t [m], elapsed = t [s]) with
a limits annotation and an FMI max added to its modelDescription.xml.
"""

from __future__ import annotations

import json
import math
import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from fmus.build import FmuSource, build_fmu
from orchestrator.cli import main
from orchestrator.diagnostics import LIMITS_TOOL, LimitSpec, limit_specs
from orchestrator.errors import InputError
from orchestrator.master import ColumnInfo, RunInfo
from orchestrator.observers import Recorder
from orchestrator.plotting import (
    LIMIT_GID,
    MAGNITUDE_FACTOR,
    NO_UNIT,
    PANELS_PER_ROW,
    ROWS_PER_PAGE,
    Limit,
    magnitude_groups,
    not_plotted,
    page_paths,
    panels,
    plot_results,
    resolve_limits,
    split_panels,
    typical_magnitude,
    written_files,
)
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.support.ssp_helpers import TEST_FMUS
from tests.support.summary_system import SUMMARY_FMU, probe, write_probe_system

MAX_PIXELS = 1600


def _recorder(columns: list[ColumnInfo], values: dict[str, list[float]],
              parameters: list[dict] | None = None) -> Recorder:
    """A recorder of three rows at t = 0, 0.5, 1 s holding ``values`` per column."""
    recorder = Recorder()
    info = RunInfo(0.0, 1.0, 0.5, "", "jacobi", columns=tuple(columns),
                   provenance={"parameters": parameters or []})
    recorder.start([c.name for c in columns], info)
    for row, t in enumerate((0.0, 0.5, 1.0)):
        recorder.record(t, [values[c.name][row] for c in columns])
    return recorder


def _limit_lines(axis) -> list[tuple[float, str]]:  # type: ignore[no-untyped-def]
    """(y, label) of every limit line of a panel, lowest first."""
    lines = [line for line in axis.get_lines() if line.get_gid() == LIMIT_GID]
    return sorted((float(line.get_ydata()[0]), line.get_label()) for line in lines)


def _panel(pages, title: str):  # type: ignore[no-untyped-def]
    (axis,) = [a for page in pages for a in page.figure.axes
               if a.get_visible() and a.get_title(loc="left") == title]
    return axis


# -- grouping by magnitude --------------------------------------------------------------

def test_magnitude_groups_split_an_angle_from_a_tracking_error() -> None:
    groups = magnitude_groups({"theta": 1.57, "q": 1.5707963, "peak_tracking_error": 2.2e-6})
    assert groups == [["theta", "q"], ["peak_tracking_error"]]


def test_magnitude_groups_keep_the_order_and_bound_the_ratio_in_a_group() -> None:
    # Going down: 100 opens; 10 is 100/10 = factor -> joins; 9.99 is 100/9.99 > factor
    # -> opens; 1.5 is 9.99/1.5 = 6.7 -> joins; zero joins the first group.
    magnitudes = {"a": 1.5, "b": 100.0, "zero": 0.0, "c": 10.0, "d": 9.99}
    assert magnitude_groups(magnitudes, factor=10.0) == [["b", "zero", "c"], ["a", "d"]]
    assert magnitude_groups(magnitudes, factor=1000.0) == [["a", "b", "zero", "c", "d"]]
    assert magnitude_groups({"x": 0.0, "y": math.nan}) == [["x", "y"]]
    assert magnitude_groups({}) == []
    with pytest.raises(ValueError, match="must be > 1"):
        magnitude_groups({"x": 1.0}, factor=1.0)


def test_the_typical_magnitude_is_the_largest_finite_absolute_value() -> None:
    assert typical_magnitude([0.5, -1.57, math.nan, 1.0]) == 1.57
    assert typical_magnitude([math.nan, math.inf]) == 0.0
    assert typical_magnitude([]) == 0.0


def test_a_joint_angle_and_its_tracking_error_get_panels_of_their_own(tmp_path: Path) -> None:
    columns = [ColumnInfo("rotation.q", "rotation", "q", "Real", "rad"),
               ColumnInfo("rotation.peak_tracking_error", "rotation", "peak_tracking_error",
                          "Real", "rad"),
               ColumnInfo("rotation.theta", "rotation", "theta", "Real", "rad")]
    recorder = _recorder(columns, {"rotation.q": [-1.57, 0.0, 1.57],
                                   "rotation.peak_tracking_error": [0.0, 1e-6, 2e-6],
                                   "rotation.theta": [-1.57, 0.1, 1.57]})
    found = split_panels(recorder)
    assert [(p.title, p.columns, p.magnitude) for p in found] == [
        ("rotation [rad] (1/2)", ("rotation.q", "rotation.theta"), 1.57),
        ("rotation [rad] (2/2)", ("rotation.peak_tracking_error",), 2e-6)]
    pages = plot_results(recorder, tmp_path / "p.png")
    error = _panel(pages, "rotation [rad] (2/2)")
    assert [line.get_label() for line in error.get_lines()] == ["peak_tracking_error"]
    low, high = error.get_ylim()
    assert high < 1e-5  # its own scale, not that of the angle


# -- limits -----------------------------------------------------------------------------

U_MAX = [{"component": "drive", "variable": "U_max", "type": "Real", "value": 17.5,
          "unit": "V", "origin": "--set drive.U_max=17.5"}]
VOLTAGE = (LimitSpec("U_applied", "min", parameter="U_max", sign=-1.0),
           LimitSpec("U_applied", "max", parameter="U_max"))


def test_a_limit_line_is_drawn_at_plus_minus_the_runs_parameter(tmp_path: Path) -> None:
    columns = [ColumnInfo("drive.U_applied", "drive", "U_applied", "Real", "V",
                          limits=VOLTAGE),
               ColumnInfo("drive.peak_U", "drive", "peak_U", "Real", "V",
                          limits=(LimitSpec("peak_U", "max", parameter="U_max"),))]
    recorder = _recorder(columns, {"drive.U_applied": [0.0, 12.0, -9.0],
                                   "drive.peak_U": [0.0, 12.0, 12.0]}, U_MAX)
    assert resolve_limits(recorder.info) == {
        "drive.U_applied": [Limit(-17.5, "-U_max = -17.5 V"), Limit(17.5, "U_max = 17.5 V")],
        "drive.peak_U": [Limit(17.5, "U_max = 17.5 V")]}
    (page,) = plot_results(recorder, tmp_path / "p.png")
    (axis,) = page.figure.axes
    assert _limit_lines(axis) == [(-17.5, "-U_max = -17.5 V"), (17.5, "U_max = 17.5 V")]
    low, high = axis.get_ylim()
    assert low < -17.5 and high > 17.5  # the lines are inside the axis
    legend = [text.get_text() for text in axis.get_legend().get_texts()]
    assert legend == ["U_applied", "peak_U", "-U_max = -17.5 V", "U_max = 17.5 V"]


def test_fixed_bounds_and_unlimited_parameters(tmp_path: Path) -> None:
    columns = [ColumnInfo("drive.i", "drive", "i", "Real", "A", limits=(
                   LimitSpec("i", "max", parameter="I_max"),
                   LimitSpec("i", "min", parameter="I_max", sign=-1.0))),
               ColumnInfo("drive.q", "drive", "q", "Real", "rad", limits=(
                   LimitSpec("q", "min", value=-2.0), LimitSpec("q", "max", value=2.5))),
               ColumnInfo("drive.n", "drive", "n", "Integer", None, limits=(
                   LimitSpec("n", "max", parameter="missing"),))]
    parameters = [{"component": "drive", "variable": "I_max", "value": math.inf},
                  {"component": "other", "variable": "missing", "value": 3}]
    recorder = _recorder(columns, {"drive.i": [0, 1, 2], "drive.q": [0, 1, 2],
                                   "drive.n": [0, 1, 2]}, parameters)
    # inf: no limit; a parameter of another component is not this one's.
    assert resolve_limits(recorder.info) == {
        "drive.q": [Limit(-2.0, "q min = -2 rad"), Limit(2.5, "q max = 2.5 rad")]}
    assert resolve_limits(None) == {}


def test_given_limits_are_drawn_and_a_far_one_is_named_off_scale(tmp_path: Path) -> None:
    columns = [ColumnInfo("drive.i", "drive", "i", "Real", "A")]
    recorder = _recorder(columns, {"drive.i": [0.0, 0.01, 0.02]})
    given = {"drive.i": [Limit(0.1, "near = 0.1 A"), Limit(30.0, "I_max = 30 A")]}
    (page,) = plot_results(recorder, tmp_path / "p.png", limits=given)
    (axis,) = page.figure.axes
    # Up to 0.1 A the axis is 5 times the range of i, 0.02 A; up to 30 A 1500 times.
    assert _limit_lines(axis) == [(0.1, "near = 0.1 A")]
    assert [t.get_text() for t in axis.texts] == ["off scale: I_max = 30 A"]
    assert axis.get_ylim()[1] < 1.0


def test_a_limit_far_above_an_offset_signal_is_off_scale(tmp_path: Path) -> None:
    """A winding at 298.15-301.65 K (range 3.5 K): its limit of 398.15 K would make the
    axis 100 K tall, 28.6 times the range; one of 330 K, 31.85 K tall, 9.1 times."""
    columns = [ColumnInfo("drive.T", "drive", "T", "Real", "K")]
    recorder = _recorder(columns, {"drive.T": [298.15, 301.65, 300.0]})
    given = {"drive.T": [Limit(398.15, "T_max = 398.15 K"), Limit(330.0, "near = 330 K")]}
    (page,) = plot_results(recorder, tmp_path / "p.png", limits=given)
    (axis,) = page.figure.axes
    assert _limit_lines(axis) == [(330.0, "near = 330 K")]
    assert [t.get_text() for t in axis.texts] == ["off scale: T_max = 398.15 K"]
    # A panel of zeros takes any limit: there is no line to flatten.
    zeros = _recorder(columns, {"drive.T": [0.0, 0.0, 0.0]})
    (page,) = plot_results(zeros, tmp_path / "z.png", limits=given)
    assert len(_limit_lines(page.figure.axes[0])) == 2


def _with_limits(fmu: Path, dest: Path, limits: str, elapsed_max: str | None = None) -> Path:
    """A copy of ``fmu`` whose modelDescription.xml carries ``limits`` (Limit elements)
    in a ``LIMITS_TOOL`` vendor annotation, and ``max`` on the output ``elapsed``."""
    with zipfile.ZipFile(fmu) as source:
        members = {name: source.read(name) for name in source.namelist()}
    root = ElementTree.fromstring(members["modelDescription.xml"])
    vendor = root.find("VendorAnnotations")
    assert vendor is not None  # CoSummary declares summary values
    tool = ElementTree.SubElement(vendor, "Tool", name=LIMITS_TOOL)
    tool.append(ElementTree.fromstring(f"<Limits>{limits}</Limits>"))
    if elapsed_max is not None:
        (real,) = [v.find("Real") for v in root.iter("ScalarVariable")
                   if v.get("name") == "elapsed"]
        real.set("max", elapsed_max)
    members["modelDescription.xml"] = ElementTree.tostring(root, encoding="utf-8",
                                                           xml_declaration=True)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as target:
        for name, data in members.items():
            target.writestr(name, data)
    return dest


@pytest.fixture(scope="module")
def summary_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fmu(FmuSource(SUMMARY_FMU, TEST_FMUS, ()), tmp_path_factory.mktemp("fmu"))


def _folder(tmp_path: Path, summary_fmu: Path, limits: str, elapsed_max: str | None = None,
            **parameters: float) -> Path:
    folder = tmp_path / "sys"
    _with_limits(summary_fmu, folder / "resources" / f"{SUMMARY_FMU}.fmu", limits,
                 elapsed_max)
    write_probe_system(folder, probe(**parameters))
    return folder


PROBE_LIMITS = '<Limit variable="ramp" max="limit"/><Limit variable="dip" min="-limit"/>'


@pytest.mark.integration
def test_limits_an_fmu_declares_are_drawn_at_their_values_in_the_run(
        tmp_path: Path, summary_fmu: Path) -> None:
    folder = _folder(tmp_path, summary_fmu, PROBE_LIMITS, elapsed_max="3",
                     slope=1.0, limit=0.75)
    recorder = Recorder()
    run_ssp(folder, RunSettings(step_size=0.25), [recorder])
    assert recorder.info is not None
    limits = {c.name: c.limits for c in recorder.info.columns if c.limits}
    assert limits == {
        "probe.ramp": (LimitSpec("ramp", "max", parameter="limit"),),
        "probe.dip": (LimitSpec("dip", "min", parameter="limit", sign=-1.0),),
        "probe.elapsed": (LimitSpec("elapsed", "max", value=3.0),)}
    pages = plot_results(recorder, tmp_path / "p.png")
    assert _limit_lines(_panel(pages, "probe [m]")) == [(-0.75, "-limit = -0.75 m"),
                                                         (0.75, "limit = 0.75 m")]
    assert _limit_lines(_panel(pages, "probe [s]")) == [(3.0, "elapsed max = 3 s")]


@pytest.mark.integration
@pytest.mark.parametrize(("limits", "message"), [
    ('<Limit variable="ramp" max="nosuch"/>',
     "max of 'ramp' names 'nosuch', which is not a variable"),
    ('<Limit variable="ramp" max="inf"/>', "max='inf': not a finite number"),
    ('<Limit variable="ramp" max="slope"/>',
     "names 'slope' [m/s], not in the variable's unit [m]"),
    ('<Limit variable="over" max="limit"/>',
     "limit variable 'over' is a Boolean output, not a Real or Integer output"),
    ('<Limit variable="ramp"/>', "needs a variable and a min or max"),
])
def test_a_wrong_limit_declaration_is_invalid_input(
        tmp_path: Path, summary_fmu: Path, capsys: pytest.CaptureFixture,
        limits: str, message: str) -> None:
    folder = _folder(tmp_path, summary_fmu, limits)
    assert main([str(folder), "-o", str(tmp_path / "out.csv"), "-q"]) == 2
    assert message in capsys.readouterr().err


def test_limit_specs_read_numbers_names_and_signs(tmp_path: Path) -> None:
    fmu = tmp_path / "m.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", (
            '<fmiModelDescription><VendorAnnotations><Tool name="other"><Limit '
            'variable="x" max="1"/></Tool><Tool name="' + LIMITS_TOOL + '"><Limit '
            'variable="U" min=" -U_max" max="U_max"/><Limit variable="T" max="398.15"/>'
            "</Tool></VendorAnnotations></fmiModelDescription>"))
    assert limit_specs(fmu) == (LimitSpec("U", "min", parameter="U_max", sign=-1.0),
                                LimitSpec("U", "max", parameter="U_max"),
                                LimitSpec("T", "max", value=398.15))
    assert [s.text for s in limit_specs(fmu)] == ["-U_max", "U_max", "398.15"]
    with zipfile.ZipFile(tmp_path / "bad.fmu", "w") as archive:
        archive.writestr("modelDescription.xml", (
            '<fmiModelDescription><VendorAnnotations><Tool name="' + LIMITS_TOOL + '">'
            '<Limit variable="U" max="U max"/></Tool></VendorAnnotations>'
            "</fmiModelDescription>"))
    with pytest.raises(InputError, match="needs a number or a parameter name"):
        limit_specs(tmp_path / "bad.fmu")


# -- pages and files ----------------------------------------------------------------------

def _two_components() -> Recorder:
    """``big`` with more units than a page holds, ``small`` with one, ``s`` a String."""
    count = PANELS_PER_ROW * ROWS_PER_PAGE + 3
    columns = [ColumnInfo(f"big.v{i}", "big", f"v{i}", "Real", f"u{i}") for i in range(count)]
    columns += [ColumnInfo("small.x", "small", "x", "Real", "m"),
                ColumnInfo("small.s", "small", "s", "String")]
    values = {c.name: [0.0, 0.5 * (k + 1), 1.0] for k, c in enumerate(columns)}
    values["small.s"] = ["a", "b", "c"]  # type: ignore[list-item]
    return _recorder(columns, values)


def test_pages_are_files_per_component_within_the_pixel_bound(tmp_path: Path) -> None:
    pages = plot_results(_two_components(), tmp_path / "out.png")
    assert [(p.title, p.path.name, len(p.panels)) for p in pages] == [
        ("big (1/2)", "out.big.png", PANELS_PER_ROW * ROWS_PER_PAGE),
        ("big (2/2)", "out.big.page2.png", 3),
        ("small", "out.small.png", 1)]
    assert written_files(pages) == [p.path for p in pages]
    assert not (tmp_path / "out.png").exists()
    for page in pages:
        width, height = Image.open(page.path).size
        assert width <= MAX_PIXELS and height <= MAX_PIXELS, (page.path, width, height)
    note = " ".join(t.get_text() for t in pages[2].figure.texts)
    assert note == "not plotted (String): small.s"  # on its own component's page


def test_a_pdf_is_one_file_with_a_page_per_component(tmp_path: Path) -> None:
    pages = plot_results(_two_components(), tmp_path / "out.pdf")
    assert written_files(pages) == [tmp_path / "out.pdf"]
    data = (tmp_path / "out.pdf").read_bytes()
    assert len(re.findall(rb"/Type\s*/Page(?!s)", data)) == 3
    for page in pages:  # inches at 90 dpi, as the raster pages
        width, height = page.figure.get_size_inches() * 90
        assert width <= MAX_PIXELS and height <= MAX_PIXELS


def test_page_file_names_are_safe_and_unique() -> None:
    assert page_paths(Path("d/out.svg"), ["arm 1", "arm/1", "body"]) == [
        Path("d/out.arm_1.svg"), Path("d/out.arm_1-2.svg"), Path("d/out.body.svg")]
    assert page_paths(Path("d/out.PDF"), ["a", "b"]) == [Path("d/out.PDF")] * 2
    assert page_paths("x.png", ["..."]) == [Path("x.component.png")]


@pytest.mark.integration
def test_the_run_prints_and_records_the_files_it_wrote(
        tmp_path: Path, summary_fmu: Path, capsys: pytest.CaptureFixture) -> None:
    folder = _folder(tmp_path, summary_fmu, PROBE_LIMITS, slope=1.0, limit=0.75)
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "--step-size", "0.25", "--plot",
                 str(tmp_path / "fig.png")]) == 0
    written = tmp_path / "fig.probe.png"
    assert f"plot: {written}\n" in capsys.readouterr().out
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["plots"] == [str(written.resolve())] and record["status"] == "completed"
    width, height = Image.open(written).size
    assert width <= MAX_PIXELS and height <= MAX_PIXELS
    assert not (tmp_path / "fig.png").exists()
    assert main([str(folder), "-o", str(out), "-q"]) == 0  # no --plot: no plots key
    assert "plots" not in json.loads(out.with_suffix(".run.json").read_text())


def test_the_factor_is_what_the_docs_state() -> None:
    docs = (Path(__file__).resolve().parents[2] / "docs" / "orchestrator.md").read_text()
    assert MAGNITUDE_FACTOR == 10.0
    assert "differ by more than a factor of 10 get panels of their own" in " ".join(
        docs.split())


# -- the study figures --------------------------------------------------------------------

def _styles(lines) -> dict[str, tuple]:  # type: ignore[no-untyped-def]
    return {line.get_label(): (line.get_color(), line.get_linestyle(), line.get_marker())
            for line in lines if not line.get_label().startswith("_")}


def test_the_motion_time_figure_gives_each_plan_its_own_style() -> None:
    import matplotlib.pyplot as plt

    from arm2.studies import motion_time

    segment_list = motion_time.segments()
    rows = [{"segment": s["segment"], "plan": plan, "variant": "λ 50, L 100 mH",
             "duration": duration, "feasible": duration > 2.0,
             **{f"margin_{m}": (duration - 2.0) / 6.0 + k / 10
                for m in ("voltage", "following", "tilt")}}
            for s in segment_list for k, plan in enumerate(motion_time.PLANS)
            for duration in (1.0, 2.0, 4.0, 8.0)]
    fig = motion_time.draw_margins(pd.DataFrame(rows), segment_list)
    try:
        plans = list(motion_time.PLANS)
        for axis in fig.axes:
            styles = _styles(axis.get_lines())
            assert list(styles) == plans
            assert len({s[0] for s in styles.values()}) == len(plans)  # colours
            assert len({s[1] for s in styles.values()}) == len(plans)  # line styles
            assert len({s[2] for s in styles.values()}) == len(plans)  # markers
        (legend,) = fig.legends
        assert [t.get_text() for t in legend.get_texts()] == plans
        width, height = fig.get_size_inches() * 110
        assert width <= MAX_PIXELS and height <= MAX_PIXELS
    finally:
        plt.close(fig)


def test_the_robustness_figure_gives_each_plan_its_own_style() -> None:
    import matplotlib.pyplot as plt

    from arm2.studies import robustness

    action_list = robustness.actions()
    rng = np.random.default_rng(1)
    pairs = pd.DataFrame({f"{a['action']}_{plan}": rng.uniform(0.1, 2.0, 20)
                          for a in action_list for plan in ("cubic", "quintic")})
    fig = robustness.draw_ranges(pairs, action_list)
    try:
        for axis in fig.axes:
            cubic, quintic = axis.patches
            assert cubic.get_facecolor() != quintic.get_facecolor()
            assert cubic.get_edgecolor() != quintic.get_edgecolor()
            assert cubic.get_linestyle() != quintic.get_linestyle()
            assert [t.get_text() for t in axis.get_xticklabels()] == ["cubic", "quintic"]
        (legend,) = fig.legends
        assert [t.get_text() for t in legend.get_texts()] == ["cubic", "quintic"]
    finally:
        plt.close(fig)


# == What --plot draws, read back from the figures ================================================
# What ``--plot`` draws, read back from the returned pages' matplotlib figures: panels
# per component and unit, line labels, the shared time axis, the wrapping of many units
# and the String note — the gaps a sampled mutation run found in :mod:`orchestrator.plotting`.
#
# Style arguments (line widths, font sizes, colours, grid alpha) are not asserted: they
# change how a figure looks, not what it shows (docs/testing.md lists them as such).


def _plain_recorder(columns: list[ColumnInfo], with_info: bool = True) -> Recorder:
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
    pages = plot_results(_plain_recorder(columns), tmp_path / "p.png")
    drawn = {axis.get_title(loc="left"): [line.get_label() for line in axis.get_lines()]
             for axis in _axes(pages)}
    assert drawn == {"arm.tip [N]": ["force"], "arm [rad/s]": ["shaft.speed"]}


def test_without_column_information_names_come_from_the_column(tmp_path: Path) -> None:
    recorder = _plain_recorder([ColumnInfo("motor.shaft.speed", "motor", "shaft.speed", "Real")],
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
    (page,) = plot_results(_plain_recorder(columns), tmp_path / "p.png")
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
    pages = plot_results(_plain_recorder(columns), tmp_path / "p.png")
    assert [len(page.figure.axes) for page in pages] == [1, 1]  # a page per component
    assert [a.get_title(loc="left") for a in _axes(pages)] == ["a [m]", "b [m]"]


def test_a_recorder_without_columns_gives_one_empty_panel(tmp_path: Path) -> None:
    (page,) = plot_results(_plain_recorder([]), tmp_path / "p.png")
    assert len(page.figure.axes) == 1 and page.path == tmp_path / "p.png"
    assert (tmp_path / "p.png").stat().st_size > 0


def test_an_untyped_column_is_plotted_as_real(tmp_path: Path) -> None:
    recorder = _plain_recorder([ColumnInfo("a.x", "a", "x", "Real", "m")])
    recorder.columns.append("a.extra")  # recorded, but without column information
    recorder.rows = [(*row, 1.0) for row in recorder.rows]
    assert not_plotted(recorder) == []
    assert panels(recorder) == {("a", "m"): ["a.x"], ("a", NO_UNIT): ["a.extra"]}


def test_more_than_eight_string_columns_are_counted_in_the_note(tmp_path: Path) -> None:
    strings = [ColumnInfo(f"s.t{i}", "s", f"t{i}", "String", None) for i in range(10)]
    recorder = _plain_recorder([ColumnInfo("a.x", "a", "x", "Real", "m"), *strings])
    (page,) = plot_results(recorder, tmp_path / "p.png")  # s has no page: noted on a's
    (note,) = page.figure.texts
    text = " ".join(note.get_text().split())
    assert text == ("not plotted (String): s.t0, s.t1, s.t2, s.t3, s.t4, s.t5, s.t6, s.t7 "
                    "and 2 more")


def test_the_lowest_panels_show_their_time_tick_labels(tmp_path: Path) -> None:
    units = [f"u{i}" for i in range(PANELS_PER_ROW + 1)]
    columns = [ColumnInfo(f"c.v{i}", "c", f"v{i}", "Real", u) for i, u in enumerate(units)]
    (page,) = plot_results(_plain_recorder(columns), tmp_path / "p.png")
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
