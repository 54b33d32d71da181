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
