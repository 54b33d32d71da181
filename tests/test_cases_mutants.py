"""Cases (orchestrator.study.cases): exact answers for what the mutation sample found
untested: the whole message of a grid without ``=`` or of a variable varied twice,
the inverse CDF of a triangular distribution whose mode is not at an end, and the
exact form of a case id."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from orchestrator.errors import UsageError
from orchestrator.study.cases import build_cases, case_id, parse_grid
from orchestrator.study.sampling import Distribution


def test_a_grid_without_a_value_names_both_forms() -> None:
    with pytest.raises(UsageError) as refused:
        parse_grid("gain.k")
    assert str(refused.value) == ("--grid 'gain.k': expected INSTANCE.VARIABLE=v1,v2,... or "
                                  "INSTANCE.VARIABLE=start:stop:count")


def test_triangular_inverse_cdf_on_both_sides_of_the_mode() -> None:
    """triangular(a=0, mode=0.5, b=2): F(mode) = (mode - a) / (b - a) = 1/4; below it
    x = a + sqrt(u (b - a)(mode - a)), above it x = b - sqrt((1 - u)(b - a)(b - mode))."""
    values = Distribution("a.x", "triangular", (0.0, 0.5, 2.0)).ppf(np.array([0.1, 0.25, 0.5]))
    expected = [math.sqrt(0.1 * 2 * 0.5), 0.5, 2 - math.sqrt(0.5 * 2 * 1.5)]
    # measured relative difference 0; a few ulps allowed for scipy's evaluation
    assert [float(v) for v in values] == pytest.approx(expected, rel=1e-15)


def test_a_variable_of_two_sources_names_both_by_file_not_line(tmp_path: Path) -> None:
    path = tmp_path / "cases.csv"
    path.write_text("a.x\n1\n2\n")
    with pytest.raises(UsageError) as refused:
        build_cases(grid=["a.x=5,6"], cases_file=path)
    assert str(refused.value) == f"a.x: varied by two case sources ({path} and grid)"


def test_a_case_id_is_the_digest_of_its_canonical_json() -> None:
    """The id's exact form (what ``--resume`` matches against tables written before):
    the first 16 hex digits of the SHA-256 of the sorted, compact JSON."""
    text = ('{"inputs":{"step_size":0.01,"system":"ab"},'
            '"overrides":[["a.x","1"],["b.y","true"]]}')
    assert case_id({"system": "ab", "step_size": 0.01}, [("a.x", "1"), ("b.y", "true")]) == (
        hashlib.sha256(text.encode()).hexdigest()[:16])
