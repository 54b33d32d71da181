"""The Python API refuses an argument of the wrong kind with an OrchestratorError naming
it, and runs from several threads with relative paths: every path is made absolute
before any FMU is loaded (fmpy changes the working folder while it loads a library)."""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any

import pytest

import orchestrator
from orchestrator import slave
from orchestrator.errors import UsageError
from orchestrator.settings import flag_argument, path_argument, paths_argument, seconds_argument
from tests.summary_system import gain_chain

pytestmark = pytest.mark.integration
THREADS = int(os.environ.get("THREADS", 4))


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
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
def test_an_argument_of_the_wrong_kind_is_named(chain: Path, arguments: dict,
                                                message: str) -> None:
    with pytest.raises(UsageError) as caught:
        orchestrator.simulate(chain, **arguments)
    assert str(caught.value).startswith(message)


def test_output_naming_a_folder_is_refused_by_the_output_check(chain: Path) -> None:
    with pytest.raises(UsageError, match=r"^output .*: is a folder; give a file name"):
        orchestrator.simulate(chain, output=chain)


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
def test_a_sweep_argument_of_the_wrong_kind_is_named(chain: Path, arguments: dict,
                                                      message: str) -> None:
    with pytest.raises(UsageError) as caught:
        orchestrator.sweep(chain, grid={"gain.k": [1, 2]}, **arguments)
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
        chain: Path, monkeypatch: pytest.MonkeyPatch) -> None:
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
    monkeypatch.chdir(chain.parent)
    failures: list[str] = []

    def run(k: int) -> None:
        for j in range(3):
            try:
                result = orchestrator.simulate(chain.name, parameters={"gain.k": k + 1},
                                               output=f"out_{k}_{j}.csv")
                assert result.output == chain.parent / f"out_{k}_{j}.csv"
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
    written = sorted(p.name for p in chain.parent.glob("out_*.csv"))
    assert written == sorted(f"out_{k}_{j}.csv" for k in range(THREADS) for j in range(3))
