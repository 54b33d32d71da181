"""The Python API (:func:`orchestrator.simulate`, results, errors) on test FMUs with
exactly known answers, and the example script of docs/examples."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmpy.util import read_csv

import orchestrator
from orchestrator import slave
from orchestrator.errors import UsageError
from orchestrator.settings import (
    flag_argument,
    parameter_text,
    path_argument,
    paths_argument,
    seconds_argument,
)
from tests.support.ssp_helpers import component, connection, inline_parameters, write_ssd
from tests.support.summary_system import (
    build_fmus,
    gain_chain,
    probe,
    system_folder,
    write_probe_system,
)

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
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
    from tests.support.ssp_helpers import write_ssv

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


# == Arguments of the wrong kind, threads and relative paths ======================================
# The Python API refuses an argument of the wrong kind with an OrchestratorError naming
# it, and runs from several threads with relative paths: every path is made absolute
# before any FMU is loaded (fmpy changes the working folder while it loads a library).


THREADS = int(os.environ.get("THREADS", 4))


@pytest.fixture(scope="module")
def argument_chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ramp -> gain (k = 2) -> integrator, stop time 1 s, step 0.1 s."""
    return gain_chain(tmp_path_factory.mktemp("api_arguments"), 0.1, stop_time=1.0)


@pytest.mark.parametrize(("arguments", "message"), [
    ({"parameters": "gain.k=2"}, "parameters: str 'gain.k=2' is not a mapping of "
                                 "INSTANCE.VARIABLE to value (e.g. {'gain.k': 2})"),
    ({"parameters": [("gain.k", 2)]}, "parameters: list [('gain.k', 2)] is not a mapping"),
    ({"parameter_sets": "set.ssv"}, "parameter_sets: 'set.ssv' is one path; give a list "
                                    "of paths (parameter_sets=['set.ssv'])"),
    ({"parameter_sets": [3]}, "parameter_sets[0]: int 3 is not a path"),
    ({"parameter_sets": 3}, "parameter_sets: int 3 is not a list of paths"),
    ({"event_times": "0.5"}, "event_times: '0.5' is not a list of numbers of seconds"),
    ({"event_times": [0.5, "x"]}, "event_times[1]: 'x' is not a number of seconds"),
    ({"event_times": 0.5}, "event_times: 0.5 is not a list of numbers of seconds"),
    ({"strict": "no"}, "strict: 'no' is not True or False"),
    ({"strict": 1}, "strict: 1 is not True or False"),
    ({"algorithm": 3}, "algorithm: 3 is not 'gauss-seidel' or 'jacobi'"),
    ({"output": ""}, "output: an empty path"),
    ({"output": 5}, "output: int 5 is not a path"),
])
def test_an_argument_of_the_wrong_kind_is_named(argument_chain: Path, arguments: dict,
                                                message: str) -> None:
    with pytest.raises(UsageError) as caught:
        orchestrator.simulate(argument_chain, **arguments)
    assert str(caught.value).startswith(message)


def test_output_naming_a_folder_is_refused_by_the_output_check(argument_chain: Path) -> None:
    with pytest.raises(UsageError, match=r"^output .*: is a folder; give a file name"):
        orchestrator.simulate(argument_chain, output=argument_chain)


@pytest.mark.parametrize(("arguments", "message"), [
    ({"parameters": "gain.k=2"}, "parameters: 'gain.k=2' is not a mapping"),
    ({"parameter_sets": "set.ssv"}, "parameter_sets: 'set.ssv' is one path"),
    ({"metric_files": "m.txt"}, "metric_files: 'm.txt' is one path"),
    ({"event_times": "0.5"}, "event_times: '0.5' is not a list of numbers"),
    ({"strict": "no"}, "strict: 'no' is not True or False"),
    ({"resume": "yes", "output_dir": "x"}, "resume: 'yes' is not True or False"),
    ({"lhs": 1}, "lhs: 1 is not True or False"),
    ({"keep_results": None}, "keep_results: None is not True or False"),
    ({"reuse": "false"}, "reuse: 'false' is not True or False"),
    ({"output_dir": 3}, "output_dir: int 3 is not a path"),
])
def test_a_sweep_argument_of_the_wrong_kind_is_named(argument_chain: Path, arguments: dict,
                                                      message: str) -> None:
    with pytest.raises(UsageError) as caught:
        orchestrator.sweep(argument_chain, grid={"gain.k": [1, 2]}, **arguments)
    assert str(caught.value).startswith(message)


def test_the_argument_helpers() -> None:
    assert path_argument("p", "a/b") == Path(os.getcwd()) / "a" / "b"
    assert path_argument("p", Path("/x/../y")) == Path("/y")  # normalised, not resolved
    assert paths_argument("s", ("a", Path("/b"))) == (Path.cwd() / "a", Path("/b"))
    assert paths_argument("s", []) == ()
    assert flag_argument("f", True) is True and flag_argument("f", False) is False
    assert seconds_argument("t", [1, 2.5]) == (1.0, 2.5)
    for bad in (b"a", None):
        with pytest.raises(UsageError, match="is not a path"):
            path_argument("p", bad)


def test_threads_with_relative_paths_each_get_their_own_results(
        argument_chain: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Four threads, relative system and output paths, each loading its FMUs while the
    others run: every result file lands where it was asked, with its own gain. Library
    loads are widened (a pause with fmpy inside the library's folder) so that, without
    the lock, the other threads' relative paths would resolve there."""
    original = slave.FMU2Slave

    def slow_load(**kwargs: Any) -> Any:
        fmu = original(**kwargs)
        here = os.getcwd()
        os.chdir(kwargs["unzipDirectory"])  # where fmpy is while it loads the library
        threading.Event().wait(0.02)
        os.chdir(here)
        return fmu

    monkeypatch.setattr(slave, "FMU2Slave", slow_load)
    monkeypatch.chdir(argument_chain.parent)
    failures: list[str] = []

    def run(k: int) -> None:
        for j in range(3):
            try:
                result = orchestrator.simulate(argument_chain.name, parameters={"gain.k": k + 1},
                                               output=f"out_{k}_{j}.csv")
                assert result.output == argument_chain.parent / f"out_{k}_{j}.csv"
                # integrator after 10 steps of explicit Euler on (k + 1) t: (k+1) h^2 55
                assert result["integrator.x"][-1] == pytest.approx((k + 1) * 0.01 * 55 / 2 * 2,
                                                                   rel=1e-12)
            except BaseException as err:  # collected: an assertion in a thread is lost
                failures.append(f"thread {k} run {j}: {type(err).__name__}: {err}")

    threads = [threading.Thread(target=run, args=(k,)) for k in range(THREADS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert failures == []
    written = sorted(p.name for p in argument_chain.parent.glob("out_*.csv"))
    assert written == sorted(f"out_{k}_{j}.csv" for k in range(THREADS) for j in range(3))
