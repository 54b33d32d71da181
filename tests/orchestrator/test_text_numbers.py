"""Text read as numbers the way the field's CSV tools read it, a byte-order mark taken
off every input file, and a distribution that overflows refused in one line."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from orchestrator.bindings import _coerce
from orchestrator.check import read_table
from orchestrator.errors import InputError, UsageError
from orchestrator.study.metrics import read_metric_file
from orchestrator.study.sampling import parse_distribution
from orchestrator.values import parse_decimal


@pytest.mark.parametrize(("text", "value"), [
    ("1.5", 1.5), (" -2e-3 ", -2e-3), ("+.5", 0.5), ("7.", 7.0), ("1E+10", 1e10),
    ("inf", float("inf")), ("-Infinity", float("-inf")), ("0", 0.0)])
def test_plain_decimal_numbers_are_read(text: str, value: float) -> None:
    assert parse_decimal(text) == value


@pytest.mark.parametrize("text", ["1_5", "١٢", "0x10", "1,5", "", " ", "1.5.2", "e5",
                                  "1.5\u00a0", "１"])
def test_what_no_csv_reader_takes_is_refused(text: str) -> None:
    with pytest.raises(ValueError, match="is not a decimal number"):
        parse_decimal(text)
    assert np.isnan(parse_decimal("nan"))


def write(path: Path, text: str, bom: bool = False) -> Path:
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8"))
    return path


def test_compare_refuses_a_digit_separator_naming_column_and_line(tmp_path: Path) -> None:
    good = read_table(write(tmp_path / "good.csv", '"time","x"\n0,1.5\n1,2\n', bom=True))
    assert good.names == ("x",) and good.values[0, 0] == 1.5
    with pytest.raises(InputError, match=r"column 'x', line 3: '1_5' is not a number"):
        read_table(write(tmp_path / "bad.csv", '"time","x"\n0,1.5\n1,1_5\n'))
    with pytest.raises(InputError, match=r"column 'x', line 2: '١' is not a number"):
        read_table(write(tmp_path / "arabic.csv", '"time","x"\n0,١\n1,2\n'))
    # true/false stay 1/0
    flags = read_table(write(tmp_path / "flags.csv", '"time","b"\n0,true\n1,false\n'))
    assert list(flags.values[:, 0]) == [1.0, 0.0]


@pytest.mark.parametrize(("value", "kind"), [("1_2", "Real"), ("٣", "Integer"),
                                             ("1_0", "Integer"), ("１", "Real")])
def test_a_set_value_is_read_as_a_csv_reader_would(value: str, kind: str) -> None:
    problems: list[str] = []
    _coerce(value, kind, "--set x.y", problems)
    assert problems and f"value {value!r} does not fit type {kind}" in problems[0]
    assert _coerce("12", "Integer", "--set x.y", []) == 12
    assert _coerce(" 2.5 ", "Real", "--set x.y", []) == 2.5


def test_a_metric_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    path = write(tmp_path / "m.metrics", "peak=max(abs(a.x))\n", bom=True)
    (metric,) = read_metric_file(path)
    assert metric.name == "peak"


def test_a_distribution_that_overflows_is_refused_in_one_line() -> None:
    spec = parse_distribution("body.c_body=lognormal(800,1)")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's RuntimeWarning would fail here
        with pytest.raises(UsageError) as caught:
            spec.ppf(np.array([0.1, 0.5]))
    assert str(caught.value) == ("--dist body.c_body: lognormal(800, 1) draws inf, beyond "
                                 "the largest finite number")
    assert parse_distribution("g.k=lognormal(0,1)").ppf(np.array([0.5])) == ["1.0"]


def test_the_log_uniform_inverse_cdf() -> None:
    """exp(ln a + (ln b − ln a) u): at u = 0, 1/2 and 3/4 of (1, 100): 1, 10, 31.6."""
    values = parse_distribution("g.k=loguniform(1,100)").ppf(np.array([0.0, 0.5, 0.75]))
    assert [float(v) for v in values] == pytest.approx([1.0, 10.0, 10**1.5], rel=1e-14)


# -- one line and exit 2 where a careless option gave a traceback ----------------------

ORCHESTRATE = Path(__import__("sys").executable).with_name("orchestrate")


@pytest.mark.integration
@pytest.mark.parametrize("output", [".", "", "/", "{tmp}"])
def test_a_folder_given_as_the_results_file_is_refused(arm2_ssp: Path, tmp_path: Path,
                                                       output: str) -> None:
    import subprocess

    done = subprocess.run([str(ORCHESTRATE), str(arm2_ssp), "-o",
                           output.format(tmp=tmp_path), "--stop-time", "0.02"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("orchestrate: error: -o ") and "is a folder" in line
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_a_seed_that_is_not_a_non_negative_integer_is_refused(seed: object) -> None:
    from orchestrator.study.sampling import sample

    spec = parse_distribution("g.k=uniform(0,1)")
    with pytest.raises(UsageError, match=r"^--seed .*: must be a non-negative integer$"):
        sample(2, [spec], seed=seed)  # type: ignore[arg-type]
    assert sample(1, [spec], seed=0) == sample(1, [spec], seed=0)
