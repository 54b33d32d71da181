"""Every declared output dependency of every built FMU, checked against the model.

An importer trusts ``<ModelStructure><Outputs>``: an input missing from an output's
``dependencies`` hides direct feedthrough (a master may then read a stale value), an
input listed wrongly creates a false algebraic loop. Through fmpy, with no step in
between, each input is perturbed and every output re-read:

* an output that changes must list that input;
* an output that lists an input must change for at least one of the perturbations.

Operating point: the perturbations are made at a generic point, every Real input moved
off its start value by a non-round amount (``_generic_point``), not at the start values.
A point can hide a real dependency where a partial derivative vanishes: with BodyTilt's
arm horizontal (theta2 = 0), end.x = d3 sin(theta2) is exactly 0 whatever ``stretch.q``
is; at its start pose (theta2 = -pi/2) the stretch terms of end.z and load.rotation are
multiplied by cos(-pi/2) = 6e-17 and show only because that is not exactly zero.
The check runs right after initialization and again after
50 excited steps (a dependency that only exists in step mode shows there); an output
must change for some perturbation at one of the two points.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.fmu_harness import BUILT, Slave, open_slaves

pytestmark = pytest.mark.integration

#: Relative perturbations of an input: small, large and of both signs, so that a
#: dependency that is flat in one direction or saturates still shows.
PERTURBATIONS = (1e-3, -0.1, 0.5)


def _generic_point(slave: Slave) -> None:
    """Move every Real input to start + 0.37 (1 + 0.13 i) max(1, |start|)."""
    for i, var in enumerate(slave.real_inputs):
        start = float(var.start or 0.0)
        slave.set(var.name, start + 0.37 * (1.0 + 0.13 * i) * max(1.0, abs(start)))


def _perturbed_values(slave: Slave, name: str) -> list:
    var = slave.variables[name]
    value = slave.get(name)
    if var.type == "Boolean":
        return [not value]
    if var.type in ("Integer", "Enumeration"):
        return [value + 1, value - 1]
    return [value + p * max(1.0, abs(value)) for p in PERTURBATIONS]


def _observed(slave: Slave) -> dict[str, set[str]]:
    """Output -> the inputs whose perturbation changes it, at the current point."""
    inputs = [v.name for v in slave.md.modelVariables
              if v.causality == "input" and v.type != "String"]
    found: dict[str, set[str]] = {v.name: set() for v in slave.outputs}
    base = slave.read_outputs()
    for name in inputs:
        original = slave.get(name)
        for value in _perturbed_values(slave, name):
            slave.set(name, value)
            for var, before, after in zip(slave.outputs, base, slave.read_outputs(),
                                          strict=True):
                if after != before:
                    found[var.name].add(name)
        slave.set(name, original)
        assert slave.read_outputs() == base, f"outputs did not return after {name}"
    return found


def _declared(slave: Slave) -> dict[str, set[str]]:
    inputs = {v.name for v in slave.md.modelVariables if v.causality == "input"}
    declared = {}
    for unknown in slave.md.outputs:
        deps = unknown.dependencies
        # No dependencies attribute means "depends on every input" (FMI 2.0).
        declared[unknown.variable.name] = inputs if deps is None else {d.name for d in deps}
    return declared


@pytest.mark.parametrize("name", BUILT)
def test_declared_dependencies_match_perturbations(fmu_dir: Path, name: str) -> None:
    with open_slaves(fmu_dir / f"{name}.fmu") as (slave,):
        slave.start()
        declared = _declared(slave)
        _generic_point(slave)
        at_start = _observed(slave)
        slave.run(0, 50)
        _generic_point(slave)
        after_steps = _observed(slave)
    for output, listed in declared.items():
        for point, observed in (("after initialization", at_start),
                                ("after 50 steps", after_steps)):
            hidden = observed[output] - listed
            assert not hidden, (f"{name}.{output} changes with {sorted(hidden)} "
                                f"({point}) but does not list it")
        never = listed - at_start[output] - after_steps[output]
        assert not never, f"{name}.{output} lists {sorted(never)} but never changes with it"


def test_a_special_operating_point_hides_a_dependency(fmu_dir: Path) -> None:
    """Why the generic point: at theta2 = 0 end.x does not show its stretch.q dependency.
    Why the second point after steps: with the body at rest (after initialization) the
    Coriolis forces of its turning (2 omega x p') vanish, and the stretch load does not
    show the lateral and vertical joints' velocities, which it does once the body moves."""
    with open_slaves(fmu_dir / "BodyTilt.fmu") as (slave,):
        slave.start()
        slave.set("rotation.q", 0.0)
        horizontal = _observed(slave)
        _generic_point(slave)
        generic = _observed(slave)
        slave.run(0, 50)
        _generic_point(slave)
        moving = _observed(slave)
    assert horizontal["end.x"] == {"rotation.q"}
    assert generic["end.x"] == {"rotation.q", "stretch.q"}
    assert generic["load.stretch"] == {"rotation.q"}
    motion = {f"{j}.{s}" for j in ("rotation", "stretch", "lateral", "vertical")
              for s in ("q", "qd", "qdd")}
    assert generic["tau_load.stretch"] == motion - {"lateral.qd", "vertical.qd"}
    assert moving["tau_load.stretch"] == motion
