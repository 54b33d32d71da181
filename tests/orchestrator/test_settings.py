"""The one reading of ``INSTANCE.VARIABLE=VALUE`` and of a number written as text
(:mod:`orchestrator.settings`): the command line's ``--set`` and numbers, the API's
``parameters`` and a sweep's ``--grid`` give the same verdict on the same text, each
with its own one-line message (before, three gates and four parsers differed: the
command line took ``.x=1`` and ``--stop-time 1_5``)."""

from __future__ import annotations

import argparse

import pytest

from orchestrator import cli
from orchestrator.errors import UsageError
from orchestrator.settings import (
    finite_number,
    is_variable_name,
    parameter_overrides,
    split_assignment,
)
from orchestrator.study.cases import parse_grid, parsed_number

NAMES = {
    "gain.k": True,
    "body.tau_load.rotation": True,  # a variable name may hold dots
    "x[1].y": True,
    ".k": False,  # no instance
    "gain.": False,  # no variable
    "gain": False,
    "ga in.k": True,  # an SSD's instance names may hold blanks (and quotes)
    'x", "y.p_Real': True,
    "gain .k": False,
    "gain. k": False,
    "": False,
}


@pytest.mark.parametrize(("name", "valid"), NAMES.items())
def test_every_gate_reads_a_variable_name_alike(name: str, valid: bool) -> None:
    assert is_variable_name(name) is valid
    gates = {
        "--set": lambda: cli._assignment(f"{name}=1"),
        "parameters": lambda: parameter_overrides({name: 1}),
        "--grid": lambda: parse_grid(f"{name}=1,2"),
    }
    for gate, call in gates.items():
        if valid:
            call()
        else:
            with pytest.raises((argparse.ArgumentTypeError, UsageError)):
                call()
            assert gate  # (named for the failure message)


def test_split_assignment_strips_and_keeps_the_value_whole() -> None:
    assert not is_variable_name("gain.k=2")  # the first '=' ends the name
    assert not is_variable_name(" gain.k")  # blanks at the ends are stripped before
    assert split_assignment("  gain.k = 2 = 3 ") == ("gain.k", "2 = 3")
    assert split_assignment("plan.via=0 1 5") == ("plan.via", "0 1 5")
    with pytest.raises(ValueError, match=r"^'gain\.k' is not INSTANCE\.VARIABLE=VALUE$"):
        split_assignment("gain.k")


NUMBERS = {"1": 1.0, " -2.5e-3 ": -2.5e-3, ".5": 0.5, "1e3": 1000.0}
NOT_NUMBERS = {"1_5": "is not a number", "0x10": "is not a number", "abc": "is not a number",
               "": "is not a number", "inf": "is not a finite number",
               "nan": "is not a finite number", "-Infinity": "is not a finite number"}


@pytest.mark.parametrize(("text", "value"), NUMBERS.items())
def test_a_number_reads_the_same_everywhere(text: str, value: float) -> None:
    assert finite_number(text) == value
    assert cli._float(text) == value
    assert parsed_number(text, "--grid x.y") == value


@pytest.mark.parametrize(("text", "reason"), NOT_NUMBERS.items())
def test_a_bad_number_is_refused_alike_with_its_reason(text: str, reason: str) -> None:
    with pytest.raises(ValueError, match=f"^{reason}$"):
        finite_number(text)
    with pytest.raises(argparse.ArgumentTypeError) as cli_error:
        cli._float(text)
    assert str(cli_error.value) == f"{text!r} {reason}"
    with pytest.raises(UsageError) as grid_error:
        parsed_number(text, "--grid x.y")
    assert str(grid_error.value) == f"--grid x.y: {text.strip()!r} {reason}"
