"""A sweep is counted before it is built: a typo in a grid, a sample size or a case or
metric file that names the wrong file is refused in one line, not materialised."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.errors import UsageError
from orchestrator.study import cases
from orchestrator.study.cases import (
    MAX_CASES,
    build_cases,
    grid_cases,
    parse_grid,
    read_cases,
)
from orchestrator.study.metrics import MAX_METRIC_FILE_BYTES, read_metric_file
from orchestrator.study.sampling import parse_distribution, sample
from orchestrator.values import read_text_within

REPO = Path(__file__).resolve().parents[3]
U = "rotation.U_max=uniform(20,30)"


def test_a_range_beyond_the_limit_is_refused() -> None:
    with pytest.raises(UsageError) as caught:
        parse_grid("gain.k=0:1:1000000", limit=1000)
    assert str(caught.value) == ("--grid gain.k: 1000000 cases, more than the 1000 a sweep "
                                 "may have (--max-cases N raises the limit)")
    assert len(parse_grid("gain.k=0:1:1000", limit=1000)[1]) == 1000  # the limit itself
    assert len(parse_grid(f"gain.k=0:1:{MAX_CASES}")[1]) == MAX_CASES  # the default


def test_the_factorial_product_is_counted() -> None:
    assert len(grid_cases(["a.x=1,2,3", "b.y=4,5"], limit=6)) == 6
    with pytest.raises(UsageError, match=r"^--grid \(3 x 2 values\): 6 cases, more than "
                                         "the 5 a sweep"):
        grid_cases(["a.x=1,2,3", "b.y=4,5"], limit=5)
    with pytest.raises(UsageError, match=r"\(1000 x 1000 values\): 1000000 cases, more "
                                         f"than the {MAX_CASES}"):
        grid_cases(["a.x=0:1:1000", "b.y=0:1:1000"])


def test_a_sample_beyond_the_limit_is_refused() -> None:
    dist = [parse_distribution(U)]
    assert len(sample(4, dist, limit=4)) == 4
    with pytest.raises(UsageError, match="^--sample 5: 5 cases, more than the 4 a sweep"):
        sample(5, dist, limit=4)
    with pytest.raises(UsageError, match=f"--sample 1000000: 1000000 cases, more than the "
                                         f"{MAX_CASES}"):
        sample(1_000_000, dist)
    for count in (2.5, True, "3"):
        with pytest.raises(UsageError, match="must be a whole number of cases"):
            sample(count, dist)  # type: ignore[arg-type]


def test_the_sources_combined_are_counted_and_the_limit_can_be_raised() -> None:
    kwargs = {"grid": ["planner.order=3,5"], "sample_count": 3, "distributions": [U]}
    assert len(build_cases(**kwargs, max_cases=6)) == 6
    with pytest.raises(UsageError, match=r"^the sweep \(2 x 3 cases of its sources\): 6 "
                                         r"cases, more than the 5 a sweep may have"):
        build_cases(**kwargs, max_cases=5)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(UsageError, match=f"--max-cases {bad!r}: must be a whole"):
            build_cases(grid=["a.x=1"], max_cases=bad)  # type: ignore[arg-type]
    # the default limit applies to the product too (each source alone is under it)
    with pytest.raises(UsageError, match="10000000 cases, more than the 100000"):
        build_cases(grid=["a.x=0:1:1000", "b.y=0:1:10000"])


def test_a_case_file_is_read_within_bounds(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(UsageError, match=r"^--cases /dev/zero: larger than 67108864 bytes"):
        read_cases("/dev/zero")
    rows = tmp_path / "rows.csv"
    rows.write_text("a.x\n" + "".join(f"{k}\n" for k in range(11)))
    assert len(read_cases(rows, limit=11)) == 11
    with pytest.raises(UsageError, match=rf"^--cases {rows} \(at line 12\): 11 cases, "
                                         "more than the 10"):
        read_cases(rows, limit=10)
    monkeypatch.setattr(cases, "MAX_CASE_FILE_BYTES", rows.stat().st_size - 1)
    with pytest.raises(UsageError, match="larger than"):
        read_cases(rows)


def test_a_metric_file_is_read_within_bounds(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=r"^/dev/zero: the metric file: larger than "
                                         f"{MAX_METRIC_FILE_BYTES} bytes"):
        read_metric_file(Path("/dev/zero"))
    exact = tmp_path / "exact.txt"
    exact.write_bytes(b"\xef\xbb\xbfpeak = max(abs(body.tilt))\n")
    assert [m.name for m in read_metric_file(exact)] == ["peak"]


def test_the_bounded_reader_keeps_the_limit_itself(tmp_path: Path) -> None:
    text = tmp_path / "t.txt"
    text.write_bytes(b"\xef\xbb\xbfabc")
    assert read_text_within(text, 6, "t") == "abc"  # 6 bytes: accepted
    with pytest.raises(ValueError, match="^t: larger than 5 bytes"):
        read_text_within(text, 5, "t")


# Each in a process limited to 2 GiB of address space: a sweep materialised before it
# is counted ends there in a MemoryError (the test fails) instead of filling the machine.
_LIMITED = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
from orchestrator.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("options", [
    ["--grid", "planner.order=0:1:1000000000"],
    ["--grid", "rotation.U_max=0:1:100000", "--grid", "stretch.U_max=0:1:100000"],
    ["--sample", "1000000000", "--dist", U],
    ["--cases", "/dev/zero"],
    ["--metrics", "/dev/zero", "--grid", "planner.order=3,5"],
    ["--grid", "planner.order=3,5", "--max-cases", "1"],
])
def test_the_command_refuses_in_one_line_before_running(options: list[str],
                                                         tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    done = subprocess.run([sys.executable, "-c", _LIMITED, "sweep",
                           str(REPO / "ssp" / "arm2.ssp"), "-o", str(out), *options],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    err = done.stderr.strip()
    assert done.returncode == 2, err
    assert err.count("\n") == 0 and err.startswith("orchestrate: error: ")
    assert "more than" in err or "larger than" in err
    assert not out.exists()  # nothing was started


# -- the sources as build_cases combines them (each source's own limit and message) ---

def test_each_source_is_refused_with_its_own_message(tmp_path: Path) -> None:
    rows = tmp_path / "rows.csv"
    rows.write_text("a.x\n1\n2\n3\n")
    with pytest.raises(UsageError, match=rf"^--cases {re.escape(str(rows))} \(at line 4\): "
                                         "3 cases, more than the 2"):
        build_cases(cases_file=rows, max_cases=2)
    with pytest.raises(UsageError, match=r"^--grid a\.x: 3 cases, more than the 2"):
        build_cases(grid=["a.x=0:1:3"], max_cases=2)
    with pytest.raises(UsageError, match=r"^--grid \(3 values\): 3 cases, more than the 2"):
        build_cases(grid=["a.x=1,2,3"], max_cases=2)
    with pytest.raises(UsageError, match=r"^--sample 3: 3 cases, more than the 2"):
        build_cases(sample_count=3, distributions=[U], max_cases=2)
    assert [c.overrides for c in build_cases(grid=["a.x=1"], max_cases=1)] == [
        (("a.x", "1"),)]  # the smallest limit


def test_case_rows_the_seed_and_the_latin_hypercube_reach_the_sources() -> None:
    rows = [("cases[0]", {"a.x": "1"}), ("cases[1]", {"a.x": "2"})]
    assert [c.overrides for c in build_cases(case_rows=rows)] == [(("a.x", "1"),),
                                                                  (("a.x", "2"),)]
    dist = [parse_distribution(U)]
    drawn = [dict(c.overrides) for c in build_cases(sample_count=4, distributions=[U],
                                                    lhs=True)]
    assert drawn == sample(4, dist, 0, lhs=True) != sample(4, dist, 0, lhs=False)
    assert sample(4, dist) == sample(4, dist, 0)  # seed 0 by default
    assert [dict(c.overrides) for c in build_cases(sample_count=4, distributions=[U])] == \
        sample(4, dist, 0)


def test_a_two_point_range_and_an_equals_sign_in_a_value() -> None:
    assert parse_grid("a.b=0:1:2") == ("a.b", ["0.0", "1.0"])
    assert parse_grid("a.b=x=y,z") == ("a.b", ["x=y", "z"])


def test_unreadable_case_and_metric_files_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=rf"^--cases {re.escape(str(tmp_path))}: cannot be "
                                         r"read: \[Errno 21\] Is a directory"):
        read_cases(tmp_path)
    with pytest.raises(UsageError, match=rf"^{re.escape(str(tmp_path))}: cannot read the "
                                         r"metric file: \[Errno 21\] Is a directory"):
        read_metric_file(tmp_path)
    long = tmp_path / "long.csv"
    long.write_text("a.x\n" + "1" * 200_000 + "\n")
    with pytest.raises(UsageError, match=rf"^{re.escape(str(long))}:2: field larger than "
                                         r"field limit \(131072\)$"):
        read_cases(long)
    empty = tmp_path / "empty.csv"
    empty.write_text("\n\n")
    with pytest.raises(UsageError) as caught:
        read_cases(empty)
    assert str(caught.value) == (f"--cases {empty}: empty file (expected a header of "
                                 "INSTANCE.VARIABLE names)")
    with pytest.raises(UsageError) as caught:
        sample(2, [])
    assert str(caught.value) == ("--sample needs a distribution per sampled variable "
                                 "(--dist INSTANCE.VAR=uniform(a,b), ...)")
    with pytest.raises(UsageError, match="^--dist a.b: the variable is given twice$"):
        sample(2, [parse_distribution("c.d=uniform(0,1)"),
                   parse_distribution("a.b=uniform(0,1)"),
                   parse_distribution("a.b=uniform(0,2)")])


def test_the_size_refusal_in_full(tmp_path: Path) -> None:
    big = tmp_path / "big.txt"
    big.write_bytes(b"x" * 11)
    with pytest.raises(ValueError) as caught:
        read_text_within(big, 10, "the file")
    assert str(caught.value) == ("the file: larger than 10 bytes, the most such a file may "
                                 "hold (is it the right file?)")
    assert read_text_within(big, 11, "the file") == "x" * 11
