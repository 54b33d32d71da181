"""The command line: the small conveniences a new user reaches for first, and the console
entry point and the parser called in-process."""

from __future__ import annotations

import io
import platform
import sys
from importlib.metadata import version

import pytest

from orchestrator import cli, interrupts


def test_version_names_orchestrate_and_what_runs_it(capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    with pytest.raises(SystemExit) as done:
        cli.main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == (
        f"orchestrate {version('arm2-cosim')} (fmpy {version('fmpy')}, pythonfmu "
        f"{version('pythonfmu')}, Python {platform.python_version()})\n")
    assert "--version" in cli._parser().format_help()


@pytest.mark.parametrize("name", ["results.run.json", "A.RUN.JSON", ".run.json"])
def test_an_output_named_like_a_run_record_is_refused(name: str, tmp_path) -> None:
    from orchestrator.errors import UsageError
    from orchestrator.result_files import check_outputs

    target = tmp_path / name
    stem = name[:-len(".run.json")] or "results"
    with pytest.raises(UsageError) as refused:
        check_outputs([("-o", target)], [])
    assert str(refused.value) == (f"-o {target}: is the name of a run record (*.run.json), "
                                  "which another run would overwrite or has written; give "
                                  f"another name, e.g. {stem}.csv")
    check_outputs([("-o", tmp_path / "results.csv"),
                   ("run record", tmp_path / "results.run.json")], [])  # the pair itself
    check_outputs([("-o", tmp_path / "results.run.json.csv")], [])


def test_the_command_refuses_it_before_running(tmp_path, capsys) -> None:
    target = tmp_path / "r.run.json"
    target.write_text('{"previous": "record"}')
    assert cli.main(["run", "no-such.ssp", "-o", str(target)]) == 2
    assert "is the name of a run record" in capsys.readouterr().err
    assert target.read_text() == '{"previous": "record"}'  # kept


def test_did_you_mean_names_the_closest_choice_only_when_close() -> None:
    from orchestrator.errors import did_you_mean

    assert did_you_mean("rotaton.U_max", ["rotation.U_max", "stretch.U_max"]) == \
        " (did you mean 'rotation.U_max'?)"
    assert did_you_mean("zzz", ["rotation.U_max"]) == ""
    assert did_you_mean("a", []) == ""
    assert did_you_mean("U_mx", ["U_max", "P"], "lateral.") == " (did you mean 'lateral.U_max'?)"


@pytest.mark.integration
def test_every_mistyped_name_gets_a_suggestion(arm2_ssp, capsys, tmp_path) -> None:
    code = cli.main(["validate", str(arm2_ssp), "--no-initialize", "--set",
                     "rotaton.U_max=3", "--set", "lateral.U_mx=1", "--set", "rotation.PP=2",
                     "--set", "body.xyzzy=1"])
    captured = capsys.readouterr()
    lines = (captured.err + captured.out).splitlines()
    assert code == 2
    assert lines[0].endswith("--set rotaton.U_max=3: 'rotaton.U_max' names no component of "
                             "the system (did you mean 'rotation.U_max'?)")
    assert lines[1].endswith("component 'lateral' has no variable 'U_mx' (did you mean "
                             "'lateral.U_max'?)")
    assert lines[2].endswith("(did you mean 'rotation.P'?)")
    assert lines[3].endswith("component 'body' has no variable 'xyzzy'")  # nothing close
    assert cli.main(["run", str(arm2_ssp), "--variables", "body.tlt",
                     "-o", str(tmp_path / "r.csv")]) == 2
    assert capsys.readouterr().err.strip().endswith(
        "'body.tlt' is not INSTANCE.VARIABLE of this system (did you mean 'body.tilt'?)")


def test_the_top_help_shows_the_run_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for option in ("--output", "--stop-time", "--set", "--parameter-set", "--min-step",
                   "--step-timeout", "--isolate"):
        assert option in text
    assert "see 'orchestrate run --help'" in text


def _sweeps_md_example() -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "sweeps.md").read_text()
    start = text.index("```python\nimport orchestrator\n") + len("```python\n")
    return text[start:text.index("```", start)]


@pytest.mark.integration
def test_the_sweep_example_of_the_docs_runs_pasted_as_a_script(arm2_ssp, tmp_path) -> None:
    """The documented example, pasted into a file and run (shortened to 0.1 s)."""
    import shutil
    import subprocess
    import sys

    (tmp_path / "ssp").mkdir()
    shutil.copy(arm2_ssp, tmp_path / "ssp" / "arm2.ssp")
    script = _sweeps_md_example().replace("stop_time=15.0", "stop_time=0.1")
    assert 'if __name__ == "__main__":' in script
    (tmp_path / "example.py").write_text(script)
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("V") and "planner.order" in done.stdout
    # the same without the guard: one line per worker, then sweep's own error
    unguarded = "\n".join(line.strip() for line in script.splitlines()
                          if "__main__" not in line).replace('"study"', '"again"') + "\n"
    (tmp_path / "unguarded.py").write_text(unguarded)
    done = subprocess.run([sys.executable, "unguarded.py"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1
    lines = done.stderr.splitlines()
    assert len(lines) < 40  # was a 300-line cascade of the workers' tracebacks
    # (the workers' lines and the script's traceback interleave in any order)
    assert ("orchestrate: error: sweep() called while a worker process imports this "
            'script; put the script\'s top level under if __name__ == "__main__":') in lines
    assert any(line.startswith("orchestrator.errors.UsageError: the sweep's worker "
                               "processes did not start") for line in lines)


@pytest.mark.parametrize("value", [-1, -0.5, float("inf"), float("nan"), True, "5", None])
def test_a_step_timeout_that_is_no_number_of_seconds_is_refused(value: object) -> None:
    from orchestrator.errors import UsageError
    from orchestrator.interrupts import step_timeout_argument

    if value is None:  # not given: the default
        assert step_timeout_argument(None) == 600.0
        return
    with pytest.raises(UsageError) as refused:
        step_timeout_argument(value)  # type: ignore[arg-type]
    assert str(refused.value) == (f"--step-timeout {value!r} must be a number of seconds, "
                                  "at least 0 (0: no limit)")


def test_the_resume_hint_repeats_the_command_with_resume_once(tmp_path) -> None:
    import argparse
    from pathlib import Path

    from orchestrator.errors import Interrupted
    from orchestrator.study.cli import _resume_hint

    out = tmp_path / "my study"
    args = argparse.Namespace(path=Path("s.ssp"), output=out,
                              argv=["sweep", "s.ssp", "-o", str(out), "--grid", "a.b=1,2"])
    assert _resume_hint(args, 3) == (
        f"3 case(s) finished in this run are kept in {out / 'cases.parquet'}; continue "
        f"with: orchestrate sweep s.ssp -o '{out}' --grid a.b=1,2 --resume")
    args.argv.append("--resume")
    assert _resume_hint(args, 0).endswith("--grid a.b=1,2 --resume")
    del args.argv
    assert _resume_hint(args, 1).endswith(f"orchestrate sweep s.ssp -o '{out}' --resume")
    assert str(Interrupted(2, None, "kept")) == "interrupted by SIGINT; kept"
    assert str(Interrupted(15, 1.5)) == "interrupted by SIGTERM at t = 1.5 s"


@pytest.mark.integration
def test_a_dry_run_lists_the_cases_a_sweep_would_run_and_writes_nothing(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    import orchestrator
    from tests.support.summary_system import gain_chain

    chain = gain_chain(tmp_path, 0.01)
    out = tmp_path / "study"
    planned = orchestrator.sweep(chain, grid={"gain.k": [1, 2, 4]}, output_dir=out,
                                 dry_run=True)
    assert list(planned.columns) == ["case", "case_id", "gain.k"]
    assert list(planned["gain.k"]) == ["1", "2", "4"] and not out.exists()
    assert cli.main(["sweep", str(chain), "-o", str(out), "--grid", "gain.k=1,2,4",
                     "--dry-run"]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert lines[0] == "case,case_id,gain.k" and len(lines) == 4
    assert captured.err == (f"sweep: 3 cases, checked; none run (--dry-run), {out} not "
                            "written\n")
    assert not out.exists()
    # the ids are those the sweep then runs under
    table = orchestrator.sweep(chain, grid={"gain.k": [1, 2, 4]}, output_dir=out, workers=1)
    assert list(table["case_id"]) == list(planned["case_id"])
    from orchestrator.errors import UsageError

    with pytest.raises(UsageError, match="dry_run: 'yes' is not True or False"):
        orchestrator.sweep(chain, grid={"gain.k": [1]}, dry_run="yes")


def test_no_tolerances_switches_the_sidecar_off_and_says_so(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from orchestrator.check import compare

    reference = tmp_path / "ref.csv"
    reference.write_text('"time","x"\n0,1\n1,2\n')
    (tmp_path / "ref.opt").write_text("AbsTol, 1.0\n")
    result = tmp_path / "res.csv"
    result.write_text('"time","x"\n0,1.5\n1,2.5\n')
    assert cli.main(["compare", str(result), str(reference)]) == 0  # the sidecar's band
    capsys.readouterr()
    assert cli.main(["compare", str(result), str(reference), "--no-tolerances"]) == 1
    report = capsys.readouterr().out.splitlines()
    assert report[2] == (f"tolerances: none; {tmp_path / 'ref.opt'} beside the reference is "
                         "not read (--no-tolerances)")
    assert compare(result, reference, tolerances=False).unread_tolerance_file == \
        tmp_path / "ref.opt"
    assert compare(result, reference).unread_tolerance_file is None
    (tmp_path / "ref.opt").unlink()
    assert compare(result, reference, tolerances=False).unread_tolerance_file is None
    with pytest.raises(SystemExit):
        cli.main(["compare", str(result), str(reference), "--no-tolerances",
                  "--tolerances", "x.opt"])


def test_a_sidecar_that_overrules_a_command_line_tolerance_says_so(tmp_path) -> None:
    from orchestrator.check import compare

    reference = tmp_path / "ref.csv"
    reference.write_text('"time","x","y"\n0,1,5\n1,2,6\n')
    (tmp_path / "ref.opt").write_text("AbsTol, 0.0\nAbsTol.x, 1.0\n")
    result = tmp_path / "res.csv"
    result.write_text('"time","x","y"\n0,1.5,5\n1,2.5,6\n')
    notes = compare(result, reference, atol=1e-3).overruled
    assert notes == ("note: ref.opt sets atol of 1 column(s), overruling --atol 0.001 there "
                     "(--no-tolerances: --atol for every column)",)
    assert notes[0] in compare(result, reference, atol=1e-3).report()
    assert compare(result, reference).overruled == ()  # nothing given: nothing overruled
    assert compare(result, reference, rtol=0.1).overruled == ()  # the file sets no rtol
    assert compare(result, reference, atol=1e-3, tolerance=[("x", 0.0, 2.0)]).overruled == ()
    assert compare(result, reference, atol=1e-3, tolerances=False).overruled == ()


# == The console entry point and the parser, in-process ===========================================
# The console entry point and the parser, called in-process (mutation testing maps only
# in-process calls): the arguments come from ``sys.argv`` when none are given, the
# lingering-thread guard gets the command's exit code, output streams are made to print
# undecodable file names, and ``--allow-outside-sources`` of ``validate`` is a flag.


def test_without_arguments_main_reads_sys_argv_after_the_program_name(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sys, "argv", ["orchestrate", "build", "--help"])
    monkeypatch.setattr(interrupts, "exit_if_threads_linger", lambda code: None)
    with pytest.raises(SystemExit) as done:
        cli.main()
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith("usage: orchestrate build")


def test_the_console_entry_hands_its_exit_code_to_the_lingering_thread_guard(
        monkeypatch: pytest.MonkeyPatch, tmp_path: object,
        capsys: pytest.CaptureFixture[str]) -> None:
    missing = f"{tmp_path}/missing.ssp"
    codes: list[object] = []
    monkeypatch.setattr(sys, "argv", ["orchestrate", "validate", missing])
    monkeypatch.setattr(interrupts, "exit_if_threads_linger", codes.append)
    assert cli.main() == 2
    assert codes == [2]
    assert "missing.ssp" in capsys.readouterr().err
    codes.clear()
    assert cli.main(["validate", missing]) == 2  # a caller's process: no guard
    assert codes == []


def test_strict_output_streams_escape_undecodable_bytes(
        monkeypatch: pytest.MonkeyPatch) -> None:
    out = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="strict")
    err = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="strict")
    monkeypatch.setattr(sys, "stdout", out)
    monkeypatch.setattr(sys, "stderr", err)
    cli._printable_paths()
    assert out.errors == err.errors == "surrogateescape"
    out.write("run\udcff.csv")  # a file name with the byte 0xff
    out.flush()
    assert out.buffer.getvalue() == b"run\xff.csv"


def test_validate_allow_outside_sources_is_a_flag() -> None:
    args = cli._parser().parse_args(["validate", "x.ssp", "--allow-outside-sources"])
    assert args.allow_outside_sources is True
    assert cli._parser().parse_args(["validate", "x.ssp"]).allow_outside_sources is False


# -- orchestrate sweep's parser -----------------------------------------------------------

def _sweep_args(*extra: str) -> object:
    return cli._parser().parse_args(["sweep", "x.ssp", *extra])


def test_sweep_options_parse_under_their_names() -> None:
    args = _sweep_args("-o", "study", "--grid", "rotation.P=9,10", "--grid", "planner.order=3,5",
                       "--dist", "body.k=uniform(1,2)", "--algorithm", "jacobi")
    assert str(args.output) == "study"
    assert args.grid == ["rotation.P=9,10", "planner.order=3,5"]
    assert args.dist == ["body.k=uniform(1,2)"]
    assert args.algorithm == "jacobi"


@pytest.mark.parametrize("argv", [["--grid", "a.b=1,2"],  # no -o DIR: a sweep needs one
                                  ["-o", "study", "--algorithm", "euler"]])
def test_sweep_refuses_a_missing_output_or_an_unknown_algorithm(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        _sweep_args(*argv)
    assert done.value.code == 2
    message = capsys.readouterr().err
    assert ("-o/--output" in message) if "-o" not in argv else ("euler" in message)
