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
