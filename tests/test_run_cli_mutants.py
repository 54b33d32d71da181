"""Exact answers for the run path (:mod:`orchestrator.run`), the ``orchestrate run``
command line (:mod:`orchestrator.cli`), the system checks (:mod:`orchestrator.system`)
and the comparison (:mod:`orchestrator.check.compare`), closing gaps mutation testing found.

Every test runs in-process (mutation testing maps only tests that call the code in the
test process) on the small test FMUs of ``tests/fmus``.
"""

from __future__ import annotations

import csv
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy
import pytest
from fmpy.model_description import ModelVariable

from fmus.build import FmuSource, build_fmu
from orchestrator import cli
from orchestrator.bindings import _resolve_name
from orchestrator.errors import InitializationError, InputError, SystemCheckError, UsageError
from orchestrator.run import (
    _extracted,
    _initial_inputs,
    check,
    io_sets,
    result_columns,
    run_ssp,
    summary_values,
)
from orchestrator.settings import RunSettings, stepping
from orchestrator.slave import FmuSlave
from orchestrator.ssp.reader import ParameterValue, SystemDescription
from tests.hazard_runs import hazard_system
from tests.ssp_helpers import (
    TEST_FMUS,
    build_test_fmus,
    component,
    connection,
    inline_values,
    write_ssd,
)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_test_fmus(tmp_path_factory.mktemp("fmus"))


def _system(folder: Path, fmus: dict[str, Path], *, gain_source: str | None = None,
            gain_bindings: str = "", ramp_name: str = "ramp") -> Path:
    """``ramp.y -> gain.u`` (CoRamp, CoGain) in ``folder``, stop 1 s, step 0.5 s."""
    (folder / "resources").mkdir(parents=True)
    for name in ("CoRamp", "CoGain"):
        shutil.copy(fmus[name], folder / "resources" / f"{name}.fmu")
    gain = component("gain", "CoGain", bindings=gain_bindings)
    if gain_source is not None:
        gain = gain.replace('source="resources/CoGain.fmu"', f'source="{gain_source}"')
    write_ssd(folder, [component(ramp_name, "CoRamp"), gain],
              [connection(f"{ramp_name}.y", "gain.u")], step_size=0.5)
    return folder


def _edited(fmu: Path, target: Path, edit: Callable[[str], str]) -> Path:
    """A copy of ``fmu`` with ``edit`` applied to its model description's text."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                edited = edit(data.decode())
                assert edited != data.decode()
                data = edited.encode()
            copy.writestr(item, data)
    return target


def _with_summary(fmu: Path, target: Path, entries: str) -> Path:
    """A copy of ``fmu`` whose model description declares the run-summary ``entries``
    (``<Summary .../>`` elements) in the vendor annotation the orchestrator reads."""
    annotation = ('<VendorAnnotations><Tool name="org.arm2-cosim.summary"><Summaries>'
                  f"{entries}</Summaries></Tool></VendorAnnotations>")
    return _edited(fmu, target, lambda text: text.replace(
        "<ModelVariables>", annotation + "<ModelVariables>", 1))


# -- orchestrate run: --allow-outside-sources, --step-timeout with --isolate -------------

def test_allow_outside_sources_is_a_flag_that_reaches_the_run(tmp_path: Path, fmus,
                                                              capsys) -> None:
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.copy(fmus["CoGain"], outside / "CoGain.fmu")
    folder = _system(tmp_path / "sys", fmus, gain_source="../elsewhere/CoGain.fmu")
    out = tmp_path / "out.csv"
    # Refused without the flag: exit 2, the source named.
    assert cli.main(["run", str(folder), "-o", str(out), "-q"]) == 2
    assert ("source '../elsewhere/CoGain.fmu' points outside the SSP folder; pass "
            "--allow-outside-sources") in capsys.readouterr().err
    # The flag takes no value (an option after it is still parsed as one) and the run
    # accepts the source: ramp y = t, gain k = 1, at t = 0, 0.5, 1 s.
    assert cli.main(["run", str(folder), "--allow-outside-sources", "-o", str(out),
                     "-q"]) == 0
    assert capsys.readouterr().err == ""
    with out.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(row["gain.y"]) for row in rows] == [0.0, 0.5, 1.0]


def test_step_timeout_reaches_the_isolated_run(tmp_path: Path, monkeypatch,
                                               capsys) -> None:
    # CoHazard (h = 0.01 s) sleeps 3 s in the step that ends after 0.5 s: longer than the
    # 0.5 s timeout, short enough for a run that ignores the timeout to end (exit 0).
    system = hazard_system(tmp_path / "hazard")
    monkeypatch.setenv("COHAZARD_AT", "0.5")
    monkeypatch.setenv("COHAZARD_SLEEP_STEP", "3")
    out = tmp_path / "out.csv"
    assert cli.main([str(system), "-q", "-o", str(out), "--isolate", "--step-timeout", "0.5",
                     "--stop-time", "0.6"]) == 1
    assert capsys.readouterr().err.strip() == (
        "orchestrate: error: component 'hazard' failed at t = 0.49 s: fmi2DoStep did not "
        "return within --step-timeout 0.5 s")
    with out.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 50 and float(rows[-1]["time"]) == pytest.approx(0.49, abs=1e-12)


# -- run.result_columns ------------------------------------------------------------------

def test_patterns_add_up_and_a_pattern_matching_nothing_is_named(tmp_path: Path,
                                                                 fmus) -> None:
    system = check(_system(tmp_path / "sys", fmus))
    assert result_columns(system, ["gain.*", "ramp.*"]) == [
        ("gain", "y"), ("ramp", "y"), ("ramp", "next_event_time")]
    # a repeated match is listed once
    assert result_columns(system, ["ramp.y", "*.y"]) == [("ramp", "y"), ("gain", "y")]
    with pytest.raises(UsageError) as err:
        result_columns(system, ["gain.z*"])
    assert str(err.value) == "--variables: pattern 'gain.z*' matches no output"


def test_a_plain_name_is_not_a_pattern_whatever_its_letters(tmp_path: Path, fmus) -> None:
    # A parameter is no output: as a pattern it would match nothing.
    system = check(_system(tmp_path / "sys", fmus, ramp_name="rampXX"))
    assert result_columns(system, ["rampXX.slope"]) == [("rampXX", "slope")]


# -- run.summary_values ------------------------------------------------------------------

def _summary_system(tmp_path: Path, fmus, entries: str) -> Path:
    folder = _system(tmp_path / "sys", fmus)
    _with_summary(fmus["CoGain"], folder / "resources" / "CoGain.fmu", entries)
    return folder


def test_a_summary_variable_must_be_an_output(tmp_path: Path, fmus) -> None:
    folder = _summary_system(tmp_path, fmus,
                             '<Summary variable="k" reduce="max" label="gain"/>')
    with pytest.raises(InputError) as err:
        check(folder)
    assert str(err.value) == ("CoGain.fmu: component 'gain': summary variable 'k' is a "
                              "Real parameter, not a numeric output")


def test_a_summary_output_is_accepted_with_its_unit(tmp_path: Path, fmus) -> None:
    folder = _summary_system(tmp_path, fmus,
                             '<Summary variable="y" reduce="max" label="peak y"/>')
    values = summary_values(check(folder))
    assert [(v.component, v.variable, v.reduce, v.label, v.unit) for v in values] == [
        ("gain", "y", "max", "peak y", "s")]


def test_a_string_summary_value_can_only_be_final(tmp_path: Path) -> None:
    fmu = build_fmu(FmuSource("CoTypes", TEST_FMUS, ()), tmp_path / "fmu")
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    # CoTypes declares its String output 'label' with reduce="final"; make it "max".
    _edited(fmu, folder / "resources" / "CoTypes.fmu", lambda text: text.replace(
        'variable="label" reduce="final"', 'variable="label" reduce="max"'))
    write_ssd(folder, [component("types", "CoTypes")], [])
    with pytest.raises(InputError) as err:
        check(folder)
    assert str(err.value) == ("CoTypes.fmu: component 'types': summary variable 'label' "
                              'is a String: only reduce="final" applies')


# -- run.check / initialize_all ----------------------------------------------------------

def test_a_library_that_cannot_load_is_named_by_validate(tmp_path: Path, fmus,
                                                         monkeypatch) -> None:
    # fmpy changes into the library's folder to load it and stays there when loading
    # fails (then that temporary folder is removed); FmuSlave changes back, which the
    # end of this test checks. monkeypatch restores the folder even if that fails.
    monkeypatch.chdir(tmp_path)
    folder = _system(tmp_path / "sys", fmus)
    fmu = folder / "resources" / "CoGain.fmu"
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(broken, "w") as copy:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == f"binaries/{fmpy.platform}/CoGain{fmpy.sharedLibraryExtension}":
                data = b"not a shared library"
            copy.writestr(item, data)
    shutil.copy(broken, fmu)
    check(folder)  # the static checks do not load binaries
    with pytest.raises(InitializationError) as err:
        check(folder, initialize=True)
    assert len(err.value.problems) == 1
    assert err.value.problems[0].startswith(
        "CoGain.fmu: component 'gain': cannot load the FMU's binary: ")
    assert Path.cwd() == tmp_path  # not the removed folder of the library


# -- run._initial_inputs -----------------------------------------------------------------

def test_input_buffers_start_with_the_assigned_value(tmp_path: Path, fmus) -> None:
    folder = _system(tmp_path / "sys", fmus)
    system = check(folder, RunSettings(overrides=(("gain.u", "2.5"),)))
    read, write = io_sets(system, system.columns())
    with _extracted(system) as folders:
        slave = FmuSlave(system.components["gain"], folders["gain"], read["gain"],
                         write["gain"])
        _initial_inputs(system, slave)
        assert slave.write_names == {"Real": ["u"]}
        assert list(slave.write["Real"].values) == [2.5]


# -- settings.stepping and run_system----------------------------------------------------

def test_an_ssd_step_without_a_named_origin_is_from_the_ssd(tmp_path: Path) -> None:
    desc = SystemDescription("s", tmp_path / "s.ssd", {}, [], [], {}, step_size=0.02)
    assert stepping(desc, RunSettings()) == (0.02, "SSD", "gauss-seidel", "default")


def test_an_unknown_algorithm_lists_the_known_ones(tmp_path: Path, fmus) -> None:
    folder = _system(tmp_path / "sys", fmus)
    with pytest.raises(UsageError) as err:
        run_ssp(folder, RunSettings(algorithm="newton"))
    assert str(err.value) == "algorithm 'newton' is not one of gauss-seidel, jacobi"


# -- bindings._resolve_name and _assignment ----------------------------------------------

def test_an_output_calculated_by_the_fmu_cannot_be_set(tmp_path: Path, fmus) -> None:
    folder = _system(tmp_path / "sys", fmus)
    with pytest.raises(SystemCheckError) as err:
        check(folder, RunSettings(overrides=(("gain.y", "1"),)))
    assert err.value.problems == [
        "--set gain.y=1: 'gain.y' (causality output) cannot be set before initialization"]


def test_a_local_with_an_approximate_start_can_be_set(tmp_path: Path, fmus,
                                                      monkeypatch) -> None:
    # CoGain has no local: one is added to the checked system's variables.
    system = check(_system(tmp_path / "sys", fmus))
    gain = system.components["gain"]
    for initial in ("approx", "exact", "calculated"):
        monkeypatch.setitem(gain.variables, "guess", ModelVariable(
            name="guess", valueReference=9, type="Real", causality="local",
            variability="continuous", initial=initial))
        problems: list[str] = []
        found = _resolve_name("gain", ParameterValue("guess", "Real", 1.0, None, "here"),
                              system.components, system.components, problems)
        if initial == "calculated":
            assert found is None and problems == [
                "here: 'gain.guess' (causality local) cannot be set before initialization"]
        else:
            assert found == (gain, gain.variables["guess"]) and problems == []


def test_a_value_with_a_unit_for_a_variable_without_one_is_refused(tmp_path: Path,
                                                                   fmus) -> None:
    folder = _system(tmp_path / "sys", fmus,
                     gain_bindings=inline_values({"k": ("Real", "2", "s")}))
    with pytest.raises(SystemCheckError) as err:
        check(folder)
    assert len(err.value.problems) == 1
    assert err.value.problems[0].endswith(
        " -> gain.k: value 2.0 has unit 's' but 'gain.k' has no unit: give the variable a "
        "unit or the value none (it would be applied as a plain number)")


# -- comparison: a DataFrame's units, the legend ------------------------------------------

def test_a_dataframe_brings_its_units(tmp_path: Path) -> None:
    import pandas

    from orchestrator.check import compare

    frame = pandas.DataFrame({"time": [0.0, 1.0], "a": [1.0, 2.0], "b": [3.0, 4.0]})
    frame.attrs["units"] = {"a": "m", "b": ""}
    result = compare(frame, frame)
    assert result.passed
    assert [(c.name, c.unit) for c in result.columns] == [("a", "m"), ("b", None)]
    bare = pandas.DataFrame({"time": [0.0, 1.0], "a": [1.0, 2.0]})
    assert [(c.name, c.unit) for c in compare(bare, bare).columns] == [("a", None)]


def test_the_comparison_plot_labels_every_line(tmp_path: Path, monkeypatch) -> None:
    import matplotlib.figure
    import pandas

    from orchestrator.check import Comparison, compare, plot_comparison
    reference = pandas.DataFrame({"time": [0.0, 1.0], "a": [1.0, 2.0]})
    result = pandas.DataFrame({"time": [0.0, 1.0], "a": [1.0, 3.0]})  # off by 1 at 1 s
    comparison = compare(result, reference)
    # Without the tables (a Comparison built by a caller) the plot draws each column's
    # compared points: the legend still names the reference line.
    bare = Comparison(**{**comparison.__dict__, "reference_table": None,
                         "result_table": None})
    legends = []
    original = matplotlib.figure.Figure.savefig

    def capture(fig, *args, **kwargs):
        legends.extend([t.get_text() for t in axis.get_legend().get_texts()]
                       for axis in fig.axes)
        return original(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", capture)
    plot_comparison(bare, tmp_path / "plot.png")
    assert legends == [["reference", "result"], ["band", "result - reference", "outside"]]
