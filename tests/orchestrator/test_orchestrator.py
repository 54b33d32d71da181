"""The orchestrator on real FMUs with exactly known answers (test FMUs in tests/support/fmus)."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.model_description import ModelVariable
from fmpy.util import read_csv

from fmus.build import FmuSource, build_fmu
from orchestrator import cli
from orchestrator.bindings import _resolve_name
from orchestrator.cli import main
from orchestrator.errors import (
    InitializationError,
    InputError,
    SimulationError,
    SspFormatError,
    SystemCheckError,
    UnsupportedError,
    UsageError,
)
from orchestrator.observers import Recorder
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
from tests.support.hazard_runs import hazard_system
from tests.support.ssp_helpers import (
    TEST_FMUS,
    build_test_fmus,
    component,
    connection,
    inline_parameters,
    inline_values,
    write_ssd,
    write_ssv,
)

pytestmark = pytest.mark.integration

H = 0.01  # communication step of the known-answer system [s]


@pytest.fixture(scope="module")
def test_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_test_fmus(tmp_path_factory.mktemp("test_fmus"))


@pytest.fixture
def ssp_dir(tmp_path: Path, test_fmus: dict[str, Path]) -> Path:
    resources = tmp_path / "sys" / "resources"
    resources.mkdir(parents=True)
    for path in test_fmus.values():
        shutil.copy(path, resources / path.name)
    return tmp_path / "sys"


def chain_ssd(folder: Path, **kwargs) -> Path:
    """ramp -> gain (k = 2) -> integrator: x(t_n) is known in closed form."""
    elements = [component("ramp", "CoRamp"),
                component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                component("integrator", "CoIntegrator")]
    connections = [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")]
    return write_ssd(folder, elements, connections, **kwargs)


def run(path: Path, **settings) -> np.ndarray:
    recorder = Recorder()
    run_ssp(path, RunSettings(**settings), [recorder])
    return recorder.array()


# -- coupling semantics with exact answers ---------------------------------------------

def test_gauss_seidel_known_answer(ssp_dir: Path) -> None:
    """GS: the integrator sees u = 2 t_{n+1}, so x_n = h² n (n + 1)."""
    chain_ssd(ssp_dir)
    result = run(ssp_dir, step_size=H, algorithm="gauss-seidel")
    n = np.arange(len(result))
    assert np.allclose(result["time"], n * H, rtol=0, atol=1e-15)  # measured 1.1e-16; 9x
    # measured relative 3.8e-16 (x_0 = 0 exactly); 10x
    assert np.allclose(result["integrator.x"], H**2 * n * (n + 1), rtol=3.8e-15, atol=0)
    # measured relative 2.0e-16 (one rounding of 2 t); 10x
    assert np.allclose(result["gain.y"], 2 * result["time"], rtol=2e-15, atol=0)


def test_jacobi_known_answer(ssp_dir: Path) -> None:
    """Jacobi: every input comes from the outputs at t_n, so x_n = h² n (n − 1)."""
    chain_ssd(ssp_dir)
    result = run(ssp_dir, step_size=H, algorithm="jacobi")
    n = np.arange(len(result))
    # measured relative 4.8e-16 (x_0 = x_1 = 0 exactly); 10x
    assert np.allclose(result["integrator.x"], H**2 * n * (n - 1), rtol=4.7e-15, atol=0)
    # Rows are consistent at their time stamps: gain.y is 2 * ramp.y of the same row
    # (exact: doubling is exact in binary floating point).
    assert np.array_equal(result["gain.y"], 2 * result["ramp.y"])


def test_results_are_stamped_with_their_time(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir)
    result = run(ssp_dir, step_size=H)
    assert result["time"][0] == 0.0 and result["ramp.y"][0] == 0.0
    # The ramp computes t + h itself: equal to the stamp up to one rounding.
    assert np.allclose(result["ramp.y"], result["time"], rtol=0, atol=1e-15)  # measured 1.1e-16


# Unit conversions, LinearTransformations and unit errors: tests/orchestrator/ssp/test_units.py.


# -- parameters -------------------------------------------------------------------------

def test_ssv_binding_and_precedence(ssp_dir: Path) -> None:
    """Component binding k = 2, system .ssv k = 5 (higher level wins), --set last."""
    write_ssv(ssp_dir / "system.ssv", {"gain.k": 5.0, "integrator.x0": 1.5})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="system.ssv"/>'
                "</ssd:ParameterBindings>")
    elements = [component("ramp", "CoRamp"),
                component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                component("integrator", "CoIntegrator")]
    write_ssd(ssp_dir, elements, [connection("ramp.y", "gain.u"),
                                  connection("gain.y", "integrator.u")],
              system_bindings=bindings)
    result = run(ssp_dir, step_size=0.5)
    # On the 0.5-s grid every product is exact (measured: bit-identical).
    assert np.array_equal(result["gain.y"], 5 * result["time"])
    assert result["integrator.x"][0] == 1.5
    result = run(ssp_dir, step_size=0.5, overrides=(("gain.k", "7"),))
    assert np.array_equal(result["gain.y"], 7 * result["time"])


def test_prefix_binds_a_component_set_at_system_level(ssp_dir: Path) -> None:
    write_ssv(ssp_dir / "gain.ssv", {"k": 4.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="gain.ssv" '
                'prefix="gain."/></ssd:ParameterBindings>')
    write_ssd(ssp_dir, [component("ramp", "CoRamp"), component("gain", "CoGain")],
              [connection("ramp.y", "gain.u")], system_bindings=bindings)
    result = run(ssp_dir, step_size=0.5)
    assert np.array_equal(result["gain.y"], 4 * result["time"])  # exact on the 0.5-s grid


def test_parameter_set_flag(ssp_dir: Path, tmp_path: Path) -> None:
    chain_ssd(ssp_dir)
    extra = write_ssv(tmp_path / "extra.ssv", {"gain.k": -1.0})
    result = run(ssp_dir, step_size=0.5, parameter_sets=(extra,))
    assert np.array_equal(result["gain.y"], -result["time"])  # exact on the 0.5-s grid


def test_every_problem_is_reported_at_once(ssp_dir: Path) -> None:
    write_ssv(ssp_dir / "bad.ssv", {"gain.kk": 1.0, "nobody.k": 2.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="bad.ssv"/>'
                "</ssd:ParameterBindings>")
    elements = [component("ramp", "CoRamp"), component("gain", "CoGain"),
                component("integrator", "CoIntegrator")]
    connections = [connection("ramp.y", "gain.nothing"), connection("gain.u", "integrator.u"),
                   connection("ramp.y", "integrator.u"), connection("ramp.y", "ramp.slope")]
    write_ssd(ssp_dir, elements, connections, system_bindings=bindings)
    with pytest.raises(SystemCheckError) as info:
        check(ssp_dir, RunSettings(overrides=(("gain.missing", "1"),)))
    text = "\n".join(info.value.problems)
    assert "component 'gain' has no variable 'nothing'" in text
    assert "start 'gain.u' has causality 'input'" in text
    assert "end 'ramp.slope' has causality 'parameter'" in text
    assert "component 'gain' has no variable 'kk'" in text
    assert "'nobody.k' names no component" in text
    assert "component 'gain' has no variable 'missing'" in text
    assert "input 'integrator.u' is already fed by gain.u -> integrator.u" in text
    assert len(info.value.problems) == 7  # one per mistake, none twice


def test_input_fed_twice_is_an_error(ssp_dir: Path) -> None:
    write_ssd(ssp_dir, [component("ramp", "CoRamp"), component("gain", "CoGain"),
                        component("integrator", "CoIntegrator")],
              [connection("ramp.y", "integrator.u"), connection("gain.y", "integrator.u")])
    with pytest.raises(SystemCheckError, match="already fed"):
        check(ssp_dir)


def test_algebraic_loop_is_refused(ssp_dir: Path) -> None:
    write_ssd(ssp_dir, [component("a", "CoGain"), component("b", "CoGain")],
              [connection("a.y", "b.u"), connection("b.y", "a.u")])
    with pytest.raises(SystemCheckError, match=r"algebraic loop .*a\.y -> b\.u -> b\.y"):
        check(ssp_dir)


def test_feedback_without_feedthrough_is_accepted(ssp_dir: Path) -> None:
    """integrator.x has no feedthrough: the loop gain -> integrator -> gain is fine."""
    elements = [component("gain", "CoGain", bindings=inline_parameters({"k": -1.0})),
                component("integrator", "CoIntegrator",
                          bindings=inline_parameters({"x0": 1.0}))]
    write_ssd(ssp_dir, elements, [connection("integrator.x", "gain.u"),
                                  connection("gain.y", "integrator.u")])
    result = run(ssp_dir, step_size=H, algorithm="jacobi")
    n = np.arange(len(result))
    # measured relative 1.3e-15 (n roundings of the product vs one power); 10x
    assert np.allclose(result["integrator.x"], (1 - H) ** n, rtol=1.3e-14, atol=0)


# -- time grid and events -------------------------------------------------------------

def test_default_experiment_and_step_annotation(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir, stop_time=0.7, step_size=0.1)
    recorder = Recorder()
    summary = run_ssp(ssp_dir, RunSettings(), [recorder])
    assert summary.info.step_size == 0.1
    assert "org.open-simulation-platform" in summary.info.step_size_origin
    assert recorder.array()["time"][-1] == 0.7
    assert summary.steps == 7


def test_stop_time_off_grid_is_hit_exactly(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir)
    result = run(ssp_dir, step_size=0.3, stop_time=1.0)
    assert list(result["time"]) == [0.0, 0.3, 0.6, 0.9, 1.0]


def test_fmu_event_times_become_communication_points(ssp_dir: Path) -> None:
    """The ramp announces events every 0.25 s; with h = 0.1 the grid is 0.1-aligned."""
    elements = [component("ramp", "CoRamp", bindings=inline_parameters({"event_every": 0.25})),
                component("integrator", "CoIntegrator")]
    write_ssd(ssp_dir, elements, [connection("ramp.y", "integrator.u")])
    result = run(ssp_dir, step_size=0.1)
    times = [round(t, 12) for t in result["time"]]
    for event in (0.25, 0.5, 0.75):
        assert event in times
    assert times[:5] == [0.0, 0.1, 0.2, 0.25, 0.3]
    assert np.all(np.diff(result["time"]) > 0)
    assert np.max(np.diff(result["time"])) <= 0.1 + 1e-15


def test_variables_select_columns_and_patterns(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir)
    result = run(ssp_dir, step_size=0.5, variables=("integrator.*", "gain.y", "ramp.y"))
    assert result.dtype.names == ("time", "integrator.x", "integrator.steps", "gain.y",
                                  "ramp.y")
    assert list(result["integrator.steps"]) == [0, 1, 2]


def test_no_drift_over_many_steps(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir, stop_time=10.0)
    result = run(ssp_dir, step_size=1e-3, variables=("ramp.y",))
    assert len(result) == 10001
    assert result["time"][-1] == 10.0
    assert result["time"][5000] == 5.0


# -- failures ------------------------------------------------------------------------

def test_component_failure_keeps_rows_and_names_component(ssp_dir: Path,
                                                          tmp_path: Path) -> None:
    elements = [component("ramp", "CoRamp"),
                component("integrator", "CoIntegrator",
                          bindings=inline_parameters({"fail_at": 0.35}))]
    write_ssd(ssp_dir, elements, [connection("ramp.y", "integrator.u")])
    out = tmp_path / "partial.csv"
    code = main([str(ssp_dir), "-o", str(out), "--step-size", "0.1", "-q"])
    assert code == 1
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "failed"
    assert record["error"].startswith("component 'integrator' failed at t = 0.3 s")
    data = read_csv(str(out))
    assert list(np.round(data["time"], 12)) == [0.0, 0.1, 0.2, 0.3]


def test_failure_raises_simulation_error(ssp_dir: Path) -> None:
    elements = [component("integrator", "CoIntegrator",
                          bindings=inline_parameters({"fail_at": 0.05}))]
    write_ssd(ssp_dir, elements, [])
    recorder = Recorder()
    with pytest.raises(SimulationError, match="integrator.*fail_at = 0.05"):
        run_ssp(ssp_dir, RunSettings(step_size=0.01), [recorder])
    assert len(recorder.rows) == 6 and recorder.error is not None


def test_invalid_parameter_fails_initialization_with_its_name(ssp_dir: Path) -> None:
    elements = [component("integrator", "CoIntegrator",
                          bindings=inline_parameters({"fail_at": -1.0}))]
    write_ssd(ssp_dir, elements, [])
    with pytest.raises(InitializationError,
                       match="'integrator' failed to initialize: fmi2ExitInitializationMode "
                             "returned fatal: .*invalid parameter: fail_at = -1.0 must be >= 0"):
        run_ssp(ssp_dir, RunSettings(step_size=0.01), [])


# -- inputs in every accepted form ----------------------------------------------------------

def test_archive_folder_and_ssd_give_the_same_result(ssp_dir: Path, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Same rows from the three forms; every temporary folder the runs made is removed.

    The runs' temporary folders go to a private folder (``tempfile.tempdir``), so other
    processes using the shared /tmp at the same time cannot make the check fail.
    """
    ssd = chain_ssd(ssp_dir)
    archive = tmp_path / "chain.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in ssp_dir.rglob("*"):
            if path.is_file():
                zf.write(path, path.relative_to(ssp_dir).as_posix())
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    made: list[Path] = []
    mkdtemp = tempfile.mkdtemp

    def recording_mkdtemp(*args, **kwargs) -> str:
        made.append(Path(mkdtemp(*args, **kwargs)))
        return str(made[-1])

    monkeypatch.setattr(tempfile, "mkdtemp", recording_mkdtemp)
    results = [run(p, step_size=0.1) for p in (archive, ssp_dir, ssd)]
    # The archive was unpacked, and the FMUs extracted, in the private folder ...
    assert any(p.name.startswith("orchestrate_") and not p.name.startswith("orchestrate_fmu_")
               for p in made), made
    assert all(p.parent == private for p in made), made
    # ... and nothing the runs made is left.
    assert list(private.iterdir()) == [], "temporary extraction folders must be removed"
    for other in results[1:]:
        assert np.array_equal(results[0], other)


def test_schema_violation_names_file_and_line(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir)
    ssd = ssp_dir / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('<ssd:Elements>', '<ssd:Elements><ssd:Bogus/>'))
    with pytest.raises(SspFormatError, match=r"SystemStructure.ssd: invalid against the SSP "
                                             r"1.0 schema .*line \d+"):
        check(ssp_dir)


def test_unsupported_construct_is_named(ssp_dir: Path) -> None:
    chain_ssd(ssp_dir)
    ssd = ssp_dir / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace(
        "<ssd:Connections>",
        '<ssd:Connections><ssd:Connection startElement="ramp" startConnector="y" '
        'endElement="gain" endConnector="k"><ssc:BooleanMappingTransformation>'
        '<ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation>'
        "</ssd:Connection>"))
    with pytest.raises(UnsupportedError, match="BooleanMappingTransformation"):
        check(ssp_dir)


# -- the command line -----------------------------------------------------------------------

def test_cli_run_writes_csv_and_summary(ssp_dir: Path, tmp_path: Path) -> None:
    chain_ssd(ssp_dir)
    out = tmp_path / "out.csv"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", str(ssp_dir), "-o",
                           str(out), "--step-size", "0.1", "--algorithm", "jacobi",
                           "--set", "gain.k=3", "--plot", str(tmp_path / "p.png")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "jacobi" in proc.stdout and "real-time factor" in proc.stdout
    data = read_csv(str(out))
    assert data.dtype.names[0] == "time"
    assert {"ramp.y", "gain.y", "integrator.x", "integrator.steps"} <= set(data.dtype.names)
    # measured relative 2.5e-16 (the CSV holds every digit); 10x
    assert np.allclose(data["gain.y"], 3 * data["time"], rtol=2.4e-15, atol=0)
    assert (tmp_path / "p.integrator.png").stat().st_size > 1000  # a file per component
    assert f"plot: {tmp_path / 'p.ramp.png'}, " in proc.stdout


@pytest.mark.parametrize("args", [
    ["does-not-exist.ssp"],
    ["{ssp}", "--set", "gain.nope=1"],
    ["{ssp}", "--set", "gain.k=abc"],
    ["{ssp}", "--step-size", "-1"],
    ["{ssp}", "--variables", "gain.zzz"],
    ["{ssp}", "--variables", "nothing.*"],
])
def test_cli_bad_input_exits_2_with_one_line(ssp_dir: Path, args: list[str]) -> None:
    chain_ssd(ssp_dir)
    argv = [a.replace("{ssp}", str(ssp_dir)) for a in args]
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", *argv, "-q", "-o",
                           str(ssp_dir / "r.csv")], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("orchestrate: error:"), proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_validate_lists_every_problem(ssp_dir: Path, capsys: pytest.CaptureFixture) -> None:
    write_ssd(ssp_dir, [component("ramp", "CoRamp"), component("gain", "CoGain")],
              [connection("ramp.y", "gain.x"), connection("ramp.z", "gain.u")])
    assert main(["validate", str(ssp_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and err[-1].endswith("2 problem(s)")
    chain_ssd(ssp_dir)
    assert main(["validate", str(ssp_dir)]) == 0
    assert "valid: 3 components" in capsys.readouterr().out


# == The run path, `orchestrate run`, the system checks and the comparison, in-process ============
# Exact answers for the run path (:mod:`orchestrator.run`), the ``orchestrate run``
# command line (:mod:`orchestrator.cli`), the system checks (:mod:`orchestrator.system`)
# and the comparison (:mod:`orchestrator.check.compare`), closing gaps mutation testing found.
#
# Every test runs in-process (mutation testing maps only tests that call the code in the
# test process) on the small test FMUs of ``tests/support/fmus``.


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
