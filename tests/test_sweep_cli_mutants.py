"""``orchestrate sweep``'s parser and its summary (orchestrator.study.cli), in-process.

The command-line tests of tests/test_sweep.py run ``orchestrate sweep`` in
subprocesses, which mutation testing does not map; here the parser's options are
parsed in-process and :func:`run_sweep` runs on a stand-in for
:func:`orchestrator.study.sweep.sweep` that returns a table of known rows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from orchestrator import cli
from orchestrator.study import sweep as sweeps
from orchestrator.study.cli import FAILED_SHOWN, run_sweep


def _args(*extra: str) -> Any:
    return cli._parser().parse_args(["sweep", "sys.ssp", "-o", "study", *extra])


def test_typed_options_parse_to_their_types() -> None:
    args = _args("--sample", "4", "--step-timeout", "0.5", "--set", "gain.k=2",
                 "--set", "ramp.slope=1.5", "--metric", "m=max(gain.y)", "--metric",
                 "n=min(gain.y)", "--keep-results", "--parameter-set", "a.ssv",
                 "--parameter-set", "b.ssv")
    assert args.sample == 4
    assert args.step_timeout == 0.5
    assert args.overrides == [("gain.k", "2"), ("ramp.slope", "1.5")]
    assert args.metrics == ["m=max(gain.y)", "n=min(gain.y)"]
    assert args.keep_results is True
    assert args.parameter_sets == [Path("a.ssv"), Path("b.ssv")]
    plain = _args()
    assert (plain.keep_results, plain.overrides, plain.metrics, plain.sample) == (
        False, [], [], None)


def test_keep_results_takes_no_value() -> None:
    args = _args("--keep-results", "--resume")
    assert args.keep_results is True and args.resume is True


def _table(rows: list[dict[str, Any]]) -> pd.DataFrame:
    return pd.DataFrame([{"case": k, "case_id": f"id{k}", "verdict_reasons": "",
                          "error": "", **row} for k, row in enumerate(rows)])


@pytest.fixture()
def fake_sweep(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """sweeps.sweep replaced: records its arguments, reports ``ran`` rows through
    ``on_case`` and returns ``table``."""
    state: dict[str, Any] = {"ran": 0, "table": _table([{"status": "completed",
                                                        "verdict": "passed"}])}

    def sweep(path: Any, cases: Any, **kwargs: Any) -> pd.DataFrame:
        state["path"], state["cases"], state["kwargs"] = path, cases, kwargs
        for _ in range(state["ran"]):
            kwargs["on_case"]({})
        return state["table"]

    monkeypatch.setattr(sweeps, "sweep", sweep)
    return state


def test_every_option_reaches_the_sweep(fake_sweep: dict[str, Any]) -> None:
    args = _args("--cases", "c.csv", "--grid", "a.b=1,2", "--sample", "3", "--dist",
                 "a.c=uniform(0,1)", "--lhs", "--seed", "9", "--metric", "m=max(a.x)",
                 "--metrics", "m.txt", "--set", "a.d=4", "--parameter-set", "p.ssv",
                 "--stop-time", "2", "--step-size", "0.01", "--algorithm", "jacobi",
                 "--event-time", "0.5", "--strict", "--step-timeout", "3",
                 "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786", "--resume",
                 "--keep-results", "--variables", "a.x", "-q", "--max-cases", "7",
                 "--derive", "a.e={T}", "--fail-if", "m > 1", "--fail-if", "m < 0")
    assert run_sweep(args) == 0
    assert fake_sweep["path"] == Path("sys.ssp") and fake_sweep["cases"] == Path("c.csv")
    kwargs = dict(fake_sweep["kwargs"])
    assert callable(kwargs.pop("on_case"))
    assert kwargs == {
        "grid": ["a.b=1,2"], "sample": 3, "distributions": ["a.c=uniform(0,1)"],
        "lhs": True, "seed": 9, "metrics": ["m=max(a.x)"], "metric_files": [Path("m.txt")],
        "parameters": [("a.d", "4")], "parameter_sets": [Path("p.ssv")], "stop_time": 2.0,
        "step_size": 0.01, "algorithm": "jacobi", "event_times": [0.5], "strict": True,
        "step_timeout": 3.0, "workers": 2, "scheduler": "tcp://127.0.0.1:8786",
        "output_dir": Path("study"), "resume": True, "keep_results": True,
        "variables": "a.x", "progress": False, "dry_run": False, "max_cases": 7,
        "derive": ["a.e={T}"], "fail_if": ["m > 1", "m < 0"], "default_metrics": True,
            "report": True}
    assert run_sweep(_args()) == 0
    assert fake_sweep["kwargs"]["progress"] is None  # a bar when stderr is a terminal
    assert fake_sweep["kwargs"]["step_timeout"] == 600.0  # the default, not "no limit"
    assert "max_cases" not in fake_sweep["kwargs"]  # the API's own default applies
    assert run_sweep(_args("--dry-run")) == 0 and fake_sweep["kwargs"]["dry_run"] is True
    assert fake_sweep["kwargs"]["lhs"] is False


def test_the_summary_counts_cases_and_names_the_failed_ones(
        fake_sweep: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    fake_sweep["ran"] = 3
    fake_sweep["table"] = _table([
        {"status": "completed", "verdict": "passed"},
        {"status": "completed", "verdict": "warnings"},
        {"status": "failed", "verdict": "failed", "error": "it broke"},
        {"status": "completed", "verdict": "failed", "verdict_reasons": "too slow"},
        {"status": "completed", "verdict": "passed"}])
    assert run_sweep(_args()) == 1
    out, err = capsys.readouterr()
    assert out.splitlines() == [
        "sweep: 5 cases (3 run, 2 already in the table): 4 completed (1 with warnings, "
        "1 with the verdict failed), 1 failed",
        f"table: {Path('study') / 'cases.parquet'}, {Path('study') / 'cases.csv'}",
        f"report: {Path('study') / 'report.html'}"]
    assert err.splitlines() == [
        "orchestrate: case 2 (id2): failed, verdict failed: it broke",
        "orchestrate: case 3 (id3): completed, verdict failed: too slow"]


@pytest.mark.parametrize("count", [FAILED_SHOWN, FAILED_SHOWN + 2])
def test_at_most_five_failed_cases_are_named(count: int, fake_sweep: dict[str, Any],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    fake_sweep["table"] = _table([{"status": "failed", "verdict": "failed",
                                   "error": f"e{k}"} for k in range(count)])
    assert run_sweep(_args("-q")) == 1
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert lines[:FAILED_SHOWN] == [f"orchestrate: case {k} (id{k}): failed, verdict failed: "
                                    f"e{k}" for k in range(FAILED_SHOWN)]
    more = ["orchestrate: ... 2 more failed cases in the table"] if count > FAILED_SHOWN \
        else []
    assert lines[FAILED_SHOWN:] == more
