"""The Python API (:func:`orchestrator.simulate`, results, errors) on test FMUs with
exactly known answers, and the example script of docs/examples."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

import orchestrator
from orchestrator.settings import parameter_text
from tests.ssp_helpers import component, connection, inline_parameters, write_ssd
from tests.summary_system import build_fmus, probe, system_folder, write_probe_system

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parent.parent
H = 0.1  # communication step of the chain [s]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_fmus(tmp_path_factory.mktemp("api_fmus"))


@pytest.fixture
def chain(tmp_path: Path, fmus: dict[str, Path]) -> Path:
    """ramp -> gain (k = 2) -> integrator, stop time 1 s."""
    folder = system_folder(tmp_path, fmus)
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")])
    return folder


def test_simulate_known_answer_and_parameters(chain: Path) -> None:
    """Gauss-Seidel: x_n = k h^2 n (n + 1) / 2 with k from ``parameters``."""
    result = orchestrator.simulate(chain, step_size=H, algorithm="gauss-seidel",
                                   parameters={"gain.k": 3})
    n = np.arange(11)
    assert len(result) == 11 and result.status == "completed"
    assert np.allclose(result.time, n * H, rtol=0, atol=1e-15)  # measured 1.1e-16; 9x
    # measured relative 2.1e-16 (x_0 = 0 exactly); 10x
    assert np.allclose(result["integrator.x"], 1.5 * H**2 * n * (n + 1), rtol=2e-15,
                       atol=0)
    # measured relative 2.5e-16 (one rounding of 3 t); 10x
    assert np.allclose(result["gain.y"], 3 * result.time, rtol=2.4e-15, atol=0)
    assert result.columns == ("ramp.y", "ramp.next_event_time", "gain.y", "integrator.x",
                              "integrator.steps")
    assert repr(result) == ("SimulationResult(11 rows, 0 .. 1 s, 5 columns, completed, "
                            f"verdict {result.verdict})")


def test_dataframe_arrays_and_units(chain: Path) -> None:
    result = orchestrator.simulate(chain, step_size=0.5, variables="integrator.*,gain.y")
    frame = result.dataframe()
    assert list(frame.columns) == ["integrator.x", "integrator.steps", "gain.y"]
    assert frame.index.name == "time" and list(frame.index) == [0.0, 0.5, 1.0]
    assert frame["integrator.steps"].dtype == np.int64
    assert list(frame["integrator.steps"]) == [0, 1, 2]
    assert frame.attrs["units"] == {"time": "s", "integrator.x": None,
                                    "integrator.steps": None, "gain.y": "s"}
    assert result.units == frame.attrs["units"]
    arrays = result.arrays()
    assert list(arrays) == ["time", "integrator.x", "integrator.steps", "gain.y"]
    assert np.array_equal(arrays["gain.y"], frame["gain.y"].to_numpy())
    table = result.structured()
    assert table.dtype.names == ("time", "integrator.x", "integrator.steps", "gain.y")
    assert np.array_equal(table["integrator.x"], arrays["integrator.x"])
    with pytest.raises(KeyError, match="no result column 'ramp.y'"):
        result["ramp.y"]


def test_boolean_column_is_bool(tmp_path: Path, fmus: dict[str, Path]) -> None:
    """CoSummary.over = slope t > limit: False at 0 and 0.5 s, True at 1 s (limit 0.75)."""
    folder = system_folder(tmp_path, fmus)
    write_probe_system(folder, probe(limit=0.75))
    frame = orchestrator.simulate(folder, step_size=0.5, variables=["probe.over"]).dataframe()
    assert frame["probe.over"].dtype == bool
    assert list(frame["probe.over"]) == [False, False, True]


def test_record_in_memory_and_on_disk(chain: Path, tmp_path: Path) -> None:
    in_memory = orchestrator.simulate(chain, step_size=0.5)
    assert in_memory.output is None
    assert in_memory.record["status"] == "completed"
    units = {c["name"]: c["unit"] for c in in_memory.record["columns"]}
    assert units == {"ramp.y": "s", "ramp.next_event_time": "s", "gain.y": "s",
                     "integrator.x": None, "integrator.steps": None}
    out = tmp_path / "out" / "chain.csv"
    written = orchestrator.simulate(chain, step_size=0.5, output=out)
    assert written.output == out
    assert written.record == json.loads(out.with_suffix(".run.json").read_text())
    data = read_csv(str(out))
    assert np.array_equal(data["integrator.x"], written["integrator.x"])
    assert list(data["time"]) == [0.0, 0.5, 1.0]


def test_failure_keeps_rows_on_the_error(tmp_path: Path, fmus: dict[str, Path]) -> None:
    """integrator refuses to step past 0.35 s: rows 0, 0.1, 0.2, 0.3 are kept."""
    folder = system_folder(tmp_path, fmus)
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("integrator", "CoIntegrator",
                                 bindings=inline_parameters({"fail_at": 0.35}))],
              [connection("ramp.y", "integrator.u")])
    with pytest.raises(orchestrator.SimulationError, match="integrator") as info:
        orchestrator.simulate(folder, step_size=H)
    partial = info.value.result
    # The master's grid is integer ticks: the stamps are the decimal times exactly.
    assert list(partial.time) == [0.0, 0.1, 0.2, 0.3]
    assert partial.status == "failed" and partial.record["status"] == "failed"
    assert info.value.exit_code == 1


def test_non_finite_output_is_a_simulation_error(tmp_path: Path,
                                                 fmus: dict[str, Path]) -> None:
    folder = system_folder(tmp_path, fmus)
    write_probe_system(folder, probe(nan_at=0.5))
    with pytest.raises(orchestrator.NonFiniteError, match="'bad'") as info:
        orchestrator.simulate(folder, step_size=0.25)
    partial = info.value.result  # rows up to and including the one that holds the NaN
    assert list(partial.time) == [0.0, 0.25, 0.5]
    assert list(partial["probe.bad"][:2]) == [0.0, 0.0] and np.isnan(partial["probe.bad"][2])


def test_strict_turns_warnings_into_an_error(tmp_path: Path, fmus: dict[str, Path]) -> None:
    """CoSummary warns in the step that crosses 0.5 s (warn_every 0.5, h = 0.25)."""
    folder = system_folder(tmp_path, fmus)
    write_probe_system(folder, probe(warn_every=0.5))
    relaxed = orchestrator.simulate(folder, step_size=0.25)
    assert relaxed.verdict == "warnings" and relaxed.summary.warning_count == 2
    expected = "in strict mode; first warning: crossed 0.5 s"
    with pytest.raises(orchestrator.SimulationError, match=expected) as info:
        orchestrator.simulate(folder, step_size=0.25, strict=True)
    # The warning is stamped with the start of the step that crossed 0.5 s.
    assert info.value.component == "probe" and info.value.time == 0.25
    assert info.value.result.verdict == "failed" and len(info.value.result) == 5


@pytest.mark.parametrize("kwargs, error, message", [
    ({"parameters": {"gain.nope": 1}}, orchestrator.SystemCheckError, "no variable 'nope'"),
    ({"parameters": {"nodot": 1}}, orchestrator.UsageError, "'nodot' is not"),
    ({"parameters": {"gain.k": object()}}, orchestrator.UsageError, r"parameters\['gain.k'\]"),
    ({"stop_time": float("nan")}, orchestrator.UsageError, "stop_time: nan is not finite"),
    ({"step_size": "0.1"}, orchestrator.UsageError, "step_size: '0.1' is not a number"),
    ({"variables": "gain.zzz"}, orchestrator.UsageError, "'gain.zzz' is not"),
    ({"algorithm": "euler"}, orchestrator.UsageError, "algorithm 'euler'"),
])
def test_bad_input_raises_input_errors(chain: Path, kwargs: dict, error: type,
                                       message: str) -> None:
    with pytest.raises(error, match=message) as info:
        orchestrator.simulate(chain, **kwargs)
    assert isinstance(info.value, orchestrator.InputError) and info.value.exit_code == 2


def test_missing_system_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(orchestrator.InputError, match="nothing.ssp"):
        orchestrator.simulate(tmp_path / "nothing.ssp")


def test_parameter_text() -> None:
    assert parameter_text("p", [0, 1, 5, 10]) == "0 1 5 10"
    assert parameter_text("p", (0.5, 2.25)) == "0.5 2.25"
    assert parameter_text("p", np.array([1.0, 2.0])) == "1.0 2.0"
    assert parameter_text("p", 0.1) == "0.1"
    assert parameter_text("p", np.float64(1e-300)) == "1e-300"
    assert parameter_text("p", True) == "true" and parameter_text("p", False) == "false"
    assert parameter_text("p", 3) == "3" and parameter_text("p", "0 5") == "0 5"


def test_project_archive_is_built_first(monkeypatch: pytest.MonkeyPatch, chain: Path) -> None:
    """simulate() calls artifacts.ensure_built on its path (a no-op for any other path)."""
    from orchestrator import artifacts

    seen: list[Path] = []
    monkeypatch.setattr(artifacts, "ensure_built", lambda path: seen.append(path))
    orchestrator.simulate(chain, step_size=0.5)
    assert seen == [chain]


def test_compare_takes_a_result_or_a_dataframe(chain: Path, tmp_path: Path) -> None:
    """gain.y = 2 t exactly; integrator.x of the reference is off by 1 at t = 1."""
    result = orchestrator.simulate(chain, step_size=0.5, algorithm="gauss-seidel")
    reference = tmp_path / "ref.csv"
    reference.write_text('"time","gain.y","integrator.x"\n0,0,0\n0.5,1,0.5\n1,2,2.5\n')
    # Gauss-Seidel x = h^2 n (n + 1) with k = 2 -> 0, 0.5, 1.5.
    for data in (result, result.dataframe()):
        comparison = orchestrator.compare(data, reference, rtol=0, atol=1e-12)
        assert comparison["gain.y"].passed
        assert comparison["integrator.x"].worst_deviation == -1.0
        assert comparison["integrator.x"].worst_time == 1.0
        assert not comparison.passed


def test_example_script(tmp_path: Path) -> None:
    """docs/examples/simulate_arm2.py runs (2 s of arm2) and prints what the CSV holds."""
    out = tmp_path / "arm2.csv"
    proc = subprocess.run([sys.executable, str(REPO / "docs/examples/simulate_arm2.py"),
                           "--stop-time", "2", "--output", str(out)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = read_csv(str(out))
    assert data["time"][-1] == 2.0 and len(data) == 201  # the SSD's 10-ms step
    lines = dict(line.split(": ", 1) for line in proc.stdout.strip().splitlines()
                 if ": " in line)
    assert lines["status"] == "completed"
    # The script prints 10 significant digits of what the CSV holds: the same text.
    assert lines["final body.tilt"] == f"{data['body.tilt'][-1]:.10g} deg"
    peak = np.max(np.abs(data["rotation.U_applied"]))
    assert lines["peak |rotation.U_applied|"] == f"{peak:.10g} V"
    assert lines["compare with ssp/reference/arm2_ref.csv"].startswith("PASS: 41 column(s)")


def test_output_that_is_an_input_is_refused(chain: Path) -> None:
    """The command line's rules for -o hold for the API: the SSD is never overwritten."""
    ssd = chain / "SystemStructure.ssd"
    before = ssd.read_bytes()
    with pytest.raises(orchestrator.UsageError, match="SystemStructure.ssd"):
        orchestrator.simulate(chain, step_size=H, output=ssd)
    assert ssd.read_bytes() == before


def test_output_locked_by_another_run_is_refused(chain: Path, tmp_path: Path) -> None:
    from orchestrator.result_files import OutputLock

    out = tmp_path / "r.csv"
    with OutputLock(out), pytest.raises(orchestrator.UsageError, match="r.csv"):
        orchestrator.simulate(chain, step_size=H, output=out)
    assert not out.exists()
    assert orchestrator.simulate(chain, step_size=H, output=out).time[-1] == 1.0


def test_a_parameter_set_is_an_input_the_output_may_not_overwrite(chain: Path) -> None:
    from tests.ssp_helpers import write_ssv

    values = write_ssv(chain / "gain.ssv", {"gain.k": 3.0})
    before = values.read_bytes()
    with pytest.raises(orchestrator.UsageError) as raised:
        orchestrator.simulate(chain, parameter_sets=[values], output=values)
    assert "is an input of the run" in str(raised.value) and str(values) in str(raised.value)
    assert values.read_bytes() == before


def test_a_run_without_output_keeps_its_record_in_memory(chain: Path, tmp_path: Path,
                                                          monkeypatch) -> None:
    """Without ``output`` the run record is built in memory: no file is written for it
    (not even in a temporary folder), and it equals what the file of a run with an
    output holds, timings aside."""
    import orchestrator.observers as observers

    written_paths: list[Path] = []
    real_write = observers.write_atomically

    def spy(path: Path, data: bytes) -> Path:
        written_paths.append(Path(path))
        return real_write(path, data)

    monkeypatch.setattr(observers, "write_atomically", spy)
    kept = orchestrator.simulate(chain, step_size=H)
    assert written_paths == []
    assert kept.record["status"] == "completed" and kept.record["steps"] == 10
    written = orchestrator.simulate(chain, step_size=H, output=tmp_path / "out.csv")
    assert set(written_paths) == {tmp_path / "out.run.json"}
    on_disk = json.loads((tmp_path / "out.run.json").read_text())
    assert written.record == on_disk
    volatile = {"results", "started_at", "finished_at", "wall_seconds", "real_time_factor",
                "component_seconds"}
    assert ({k: v for k, v in kept.record.items() if k not in volatile}
            == {k: v for k, v in on_disk.items() if k not in volatile})
