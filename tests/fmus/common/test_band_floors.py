"""The band floor of the reference sidecars (``fmus/sidecar.py``; docs/compare.md, "Band
floors"): no shipped ``AbsTol.<column>`` is narrower than 1e-9 of its column's largest
magnitude, so that a CPU, libm or numpy that rounds differently (it moves a run by at
most 4.6e-11 of that magnitude: ``python -m tools.rounding_runs``) passes the comparison
with identical physics; above the floor the band stays 5-10x the measured error."""

from __future__ import annotations

import re
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from fmus.sidecar import BAND_FLOOR, read_sidecar, tolerance_for
from orchestrator.check import read_table
from tests.support.ssp_helpers import load_script

REPO = Path(__file__).resolve().parents[3]
ARM2_REF = REPO / "ssp" / "reference" / "arm2_ref.csv"
REFERENCES = sorted([*(REPO / "fmus").glob("*/*_ref.csv"), ARM2_REF])
#: The floor docs/compare.md states, relative to a column's largest magnitude.
DOCUMENTED_FLOOR = 1e-9


@pytest.fixture(scope="module")
def arm2_model() -> ModuleType:
    return load_script("make_arm2_reference_floors",
                       REPO / "ssp" / "reference" / "make_arm2_reference.py")


def test_every_shipped_band_is_at_least_its_floor(arm2_model: ModuleType) -> None:
    """Every column of every reference: AbsTol >= 1e-9 x its largest |value| (a column
    that is zero throughout: its absolute floor, > 0), and AbsTol is what the scripts'
    rule gives for the recorded error (so the scripts write these files again)."""
    assert len(REFERENCES) == 11
    problems = []
    for csv in REFERENCES:
        entries = read_sidecar(csv.with_suffix(".opt"))
        table = read_table(csv)
        floors: dict[str, float] = {}
        if csv == ARM2_REF:
            floors = arm2_model.band_scales(np.column_stack([table.time, table.values]))[1]
        for name in table.names:
            scale = float(np.max(np.abs(table.column(name))))
            band = float(entries[f"AbsTol.{name}"])
            recorded = float(entries[f"MeasuredError.{name}"])
            if band < DOCUMENTED_FLOOR * scale:
                problems.append(f"{csv.name}: {name}: AbsTol {band:g} below the floor")
            if scale == 0.0 and not band >= floors.get(name, 0.0) > 0.0:
                problems.append(f"{csv.name}: {name} is zero throughout, no absolute floor")
            if band != tolerance_for(recorded, scale, floors.get(name, 0.0)):
                problems.append(f"{csv.name}: {name}: AbsTol {band!r} is not the rule's band "
                                f"of the recorded error {recorded!r}")
    assert not problems, "\n".join(problems)


def test_arm2_work_of_an_unloaded_joint_has_the_floor_of_its_electrical_energy(
        arm2_model: ModuleType) -> None:
    """A mechanical work that is zero throughout gets 1e-9 of the joint's electrical
    energy, rounded up. In the whole-arm reference every joint carries a load (the
    lateral and vertical drives the arm's reactions and the body's tilt), so no column
    is zero throughout and none gets a sibling's floor; the rule itself, on a column of
    zeros beside a joint's 0.19 J: 2e-10 J."""
    table = read_table(ARM2_REF)
    data = np.column_stack([table.time, table.values])
    assert arm2_model.band_scales(data)[1] == {}
    column = arm2_model.COLUMNS.index("lateral.E_mechanical")
    electrical = arm2_model.COLUMNS.index("lateral.E_electrical")
    zeroed = data.copy()
    zeroed[:, column] = 0.0
    zeroed[:, electrical] = np.linspace(0.0, 0.19, len(zeroed))
    floors = arm2_model.band_scales(zeroed)[1]
    assert floors == {"lateral.E_mechanical": 2e-10}
    assert tolerance_for(0.0, 0.0, floors["lateral.E_mechanical"]) == 2e-10


@pytest.mark.parametrize(("measured", "scale", "floor", "above", "band_above"), [
    (3.61e-16, 0.1865, 2e-10, 3.9e-11, 3e-10),   # arm2 lateral.q [m]: 1.865e-10 rounded up
    (2e-15, 1.5707963267948966, 2e-9, 6.45e-10, 6e-9),  # servo theta [rad]
    (0.0, 15.0, 2e-8, 4.27e-9, 4e-8),            # planner next_event_time [s]: exact
    (1.67e-16, 1.0, 1e-9, 3.3e-10, 3e-9),        # a floor that is one digit as it is
])
def test_below_the_floor_the_band_is_the_floor_above_it_ten_times_the_error(
        measured: float, scale: float, floor: float, above: float, band_above: float) -> None:
    """Band = max(10 x measured rounded down to one digit, floor): an error below a
    tenth of the floor gets the floor, one above it 10x rounded down."""
    assert tolerance_for(measured, scale) == floor
    assert tolerance_for(0.0, scale) == floor
    assert tolerance_for(above, scale) == band_above
    assert 5 * above <= tolerance_for(above, scale) <= 10 * above
    # where 10x the error rounded down just reaches the floor the two agree
    assert tolerance_for(floor / 10, scale) == floor


@pytest.mark.parametrize("scale", [1e-3, 0.0439, 0.1865, 1.0, 1.5707963267948966, 2.0,
                                   9.5, 10.08, 298.15, 1e4])
def test_the_floor_is_1e9_of_the_scale_rounded_up_to_one_digit(scale: float) -> None:
    floor = tolerance_for(0.0, scale)
    assert DOCUMENTED_FLOOR * scale * (1 - 1e-12) <= floor <= 2 * DOCUMENTED_FLOOR * scale
    mantissa = f"{floor:.15e}".split("e")[0]
    assert mantissa.rstrip("0").rstrip(".") in {str(d) for d in range(1, 10)}, floor


def test_an_absolute_floor_for_a_column_that_is_zero_throughout() -> None:
    """Without a scale or an absolute floor a band may be 0 (exact match required);
    an absolute floor [column unit] gives a column of zeros a band, rounded up."""
    assert tolerance_for(0.0) == 0.0
    assert tolerance_for(0.0, 0.0, absolute=2e-10) == 2e-10
    assert tolerance_for(1e-12, 0.0, absolute=1.5e-10) == 2e-10
    assert tolerance_for(0.0, 0.1, absolute=2e-10) == 2e-10   # the larger of the two
    assert tolerance_for(0.0, 1.0, absolute=2e-10) == 1e-9
    assert tolerance_for(1e-9, 0.0, absolute=2e-10) == 1e-8   # 10x the error above both


def test_compare_md_states_the_floor_the_code_applies() -> None:
    text = (REPO / "docs" / "compare.md").read_text(encoding="utf-8")
    section = text[text.index("### Band floors"):]
    section = section[:section.index("\n## ")]
    stated = float(re.search(r"at least ([0-9.e-]+) of the column's largest", section)[1])
    assert stated == DOCUMENTED_FLOOR == BAND_FLOOR
    assert tolerance_for(0.0, 1.0) == stated  # what the sidecars' rule applies
    assert "python -m tools.rounding_runs" in section
