"""The small conveniences of the command line a new user reaches for first."""

from __future__ import annotations

import platform
from importlib.metadata import version

import pytest

from orchestrator import cli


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
    from orchestrator.outputs import check_outputs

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
