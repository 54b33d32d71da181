"""What both studies share: arm2's plan and limits read from its SSP sources, the
tracking bounds, and small statistics.

Nothing here runs a simulation; the values come from the parameter sets the archive
is built from (``ssp/arm2/parameters``), so a study follows an edited set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from arm2.build import SSP_SOURCES
from orchestrator.ssp.reader import read_ssv

PARAMETERS = SSP_SOURCES / "parameters"
JOINTS = ("rotation", "stretch", "lateral", "vertical")
#: The project's normal tracking bound, max |planned q - q| per joint unit (the
#: requirement the arm2 system tests and the drive's recovery tests hold the drives to).
TRACKING_BOUND = {"rad": 1e-3, "m": 1e-4}
JOINT_UNIT = {"rotation": "rad", "stretch": "m", "lateral": "m", "vertical": "m"}
ARCHIVE = SSP_SOURCES.parent / "arm2.ssp"


def _values(path: Path) -> dict[str, object]:
    return {value.name: value.value for value in read_ssv(path).values}


def _floats(text: object) -> list[float]:
    return [float(x) for x in str(text).replace(",", " ").split()]


@dataclass(frozen=True)
class Plan:
    """Table 1: via times [s] and per joint the via points (rad or m)."""

    times: tuple[float, ...]
    via: dict[str, tuple[float, ...]]


def table1(parameters: Path = PARAMETERS) -> Plan:
    """The planner's set ``table1.ssv``."""
    values = _values(parameters / "table1.ssv")
    return Plan(tuple(_floats(values["via_times"])),
                {joint: tuple(_floats(values[f"{joint}.via"])) for joint in JOINTS})


def slope_deg(parameters: Path = PARAMETERS) -> float:
    """The line slope of the physical body set [deg] (the inclinometer reads it at rest)."""
    return float(_values(parameters / "physical" / "body.ssv")["slope_deg"])


def body_parameters(parameters: Path = PARAMETERS) -> dict[str, float]:
    """The physical body set, name -> value (SI units of the BodyTilt readme)."""
    return {name: float(value)  # type: ignore[arg-type]
            for name, value in _values(parameters / "physical" / "body.ssv").items()}


def drive_parameters(joint: str, parameters: Path = PARAMETERS) -> dict[str, float]:
    """The physical drive set of ``joint``, name -> value (numbers only)."""
    found = {}
    for name, value in _values(parameters / "physical" / f"{joint}.ssv").items():
        try:
            found[name] = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            continue
    return found


def supply_voltage(parameters: Path = PARAMETERS) -> float:
    """U_max of the drives [V]; every physical drive set must agree."""
    limits = {float(_values(parameters / "physical" / f"{j}.ssv")["U_max"])  # type: ignore[arg-type]
              for j in JOINTS}
    if len(limits) != 1:
        raise ValueError(f"the drives' U_max differ: {sorted(limits)} V")
    return limits.pop()


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054
                    ) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or
    ``trials`` successes, which matters when one plan wins every case.
    """
    if trials <= 0:
        return (math.nan, math.nan)
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))
