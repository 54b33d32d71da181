"""The console entry point and the parser, called in-process (mutation testing maps only
in-process calls): the arguments come from ``sys.argv`` when none are given, the
lingering-thread guard gets the command's exit code, output streams are made to print
undecodable file names, and ``--allow-outside-sources`` of ``validate`` is a flag."""

from __future__ import annotations

import io
import sys

import pytest

from orchestrator import cli, interrupts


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
