"""Behaviours that one-line changes of the source used to leave unnoticed.

Each test names the behaviour it pins in its docstring; the expected values come from
the documented contract (docs/orchestrator.md, the FMUs' readme files, the docstrings of
the modules), not from running the code:

1. ``--algorithm`` wins over the SSD's ``org.arm2-cosim.master`` annotation, which wins
   over the default (Gauss-Seidel); the run record states the algorithm and its origin.
2. An output without a ``dependencies`` attribute depends on every input (FMI 2.0): it
   is re-read in the settle pass and it closes algebraic loops.
3. Every parameter of every built FMU is ``fixed``: the models read their parameters
   when initialization ends.
4. After its last via time the planner announces the last via time (a value not after
   the current time: no further event).
5. After a rejected step the next attempt is ``H * max(0.2, 0.9 * err^(-1/2))``.
6. ``orchestrate compare`` band: ``AbsTol + RelTol * |reference|``, for negative
   references as for positive ones.
"""

from __future__ import annotations

import importlib
import json
import math
import shutil
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.util import read_csv

from orchestrator.check import Table, compare
from orchestrator.cli import main
from orchestrator.errors import SystemCheckError, UsageError
from orchestrator.master import to_ticks
from orchestrator.observers import Recorder
from orchestrator.run import check, run_ssp
from orchestrator.settings import RunSettings
from orchestrator.system import EVENT_OUTPUT
from tests.orchestrator.test_adaptive import Injected, SEventSource, Stateful, adaptive_run, loop
from tests.support.fakes import FakeSlave
from tests.support.fmu_harness import BUILT, rewritten_fmu
from tests.support.ssp_helpers import (
    build_test_fmus,
    component,
    connection,
    inline_parameters,
    write_ssd,
)

MASTER_NS = "https://arm2-cosim.org/SSP/master"  # docs/orchestrator.md


@pytest.fixture(scope="module")
def test_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """CoRamp, CoGain, CoIntegrator (tests/support/fmus) and ``CoGainUndeclared``: CoGain whose
    model description lists its output without a ``dependencies`` attribute."""
    folder = tmp_path_factory.mktemp("pin_fmus")
    fmus = build_test_fmus(folder)
    fmus["CoGainUndeclared"] = _without_dependencies(fmus["CoGain"],
                                                     folder / "CoGainUndeclared.fmu")
    return fmus


def _without_dependencies(fmu: Path, target: Path) -> Path:
    """A copy of ``fmu`` whose ``ModelStructure/Outputs/Unknown`` elements declare no
    dependencies (FMI 2.0: the output then depends on every input)."""
    def edit(root: ElementTree.Element) -> None:
        unknowns = root.findall("ModelStructure/Outputs/Unknown")
        assert unknowns, "the test FMU must list its outputs"
        for unknown in unknowns:
            unknown.attrib.pop("dependencies", None)
            unknown.attrib.pop("dependenciesKind", None)

    return rewritten_fmu(fmu, target, edit)


def _system_folder(tmp_path: Path, fmus: dict[str, Path], *names: str) -> Path:
    resources = tmp_path / "sys" / "resources"
    resources.mkdir(parents=True)
    for name in names:
        shutil.copy(fmus[name], resources / f"{name}.fmu")
    return tmp_path / "sys"


def _with_master_annotation(ssd: Path, attributes: str) -> Path:
    """Add ``<m:Master attributes/>`` (the ``org.arm2-cosim.master`` annotation) to the
    system of ``ssd`` (written without annotations)."""
    annotation = ('<ssd:Annotations><ssc:Annotation type="org.arm2-cosim.master">'
                  f'<m:Master xmlns:m="{MASTER_NS}" {attributes}/></ssc:Annotation>'
                  "</ssd:Annotations>")
    text = ssd.read_text()
    assert text.count("</ssd:System>") == 1 and "<ssd:Annotations>" not in text
    ssd.write_text(text.replace("</ssd:System>", annotation + "</ssd:System>"))
    return ssd


# == 1. --algorithm against the SSD annotation, and the run record ==========================

# ramp (y = t) -> integrator (x' = u, explicit Euler with u held), h = 0.5 s, 4 steps:
# Gauss-Seidel steps the ramp first, so the integrator holds u(t_{k+1}):
# x(2) = 0.5 * (0.5 + 1 + 1.5 + 2) = 2.5; Jacobi holds u(t_k): 0.5 * (0 + 0.5 + 1 + 1.5)
# = 1.5 (docs/orchestrator.md, "Coupling algorithms").
FINAL_X = {"gauss-seidel": 2.5, "jacobi": 1.5}


def _ramp_into_integrator(tmp_path: Path, test_fmus: dict[str, Path], stop_time: float,
                          master: str | None) -> Path:
    """ramp -> integrator, with ``master`` (attributes) as the SSD's master annotation."""
    folder = _system_folder(tmp_path, test_fmus, "CoRamp", "CoIntegrator")
    ssd = write_ssd(folder, [component("ramp", "CoRamp"),
                             component("integrator", "CoIntegrator")],
                    [connection("ramp.y", "integrator.u")], stop_time=stop_time)
    if master is not None:
        _with_master_annotation(ssd, master)
    return ssd


@pytest.mark.parametrize(("option", "annotation", "algorithm", "origin"), [
    ("gauss-seidel", "jacobi", "gauss-seidel", "--algorithm"),
    ("jacobi", "gauss-seidel", "jacobi", "--algorithm"),
    (None, "jacobi", "jacobi", "SSD annotation"),
    (None, None, "gauss-seidel", "default"),
])
def test_algorithm_option_wins_over_the_ssd_and_the_record_says_so(
        tmp_path: Path, test_fmus: dict[str, Path], option: str | None,
        annotation: str | None, algorithm: str, origin: str) -> None:
    """Pins: ``--algorithm`` wins over the SSD's ``m:Master/@algorithm``, which wins over
    the default Gauss-Seidel; the run is coupled with the winner (the integrator's
    result differs between the two) and ``*.run.json`` names it in ``algorithm`` with
    where it came from in ``algorithm_origin``."""
    ssd = _ramp_into_integrator(tmp_path, test_fmus, 2.0,
                                None if annotation is None else f'algorithm="{annotation}"')
    out = tmp_path / "out.csv"
    flags = ["--algorithm", option] if option is not None else []
    assert main(["run", str(ssd), "-o", str(out), "--step-size", "0.5", "-q", *flags]) == 0
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert (record["algorithm"], record["algorithm_origin"]) == (algorithm, origin)
    x = read_csv(str(out))["integrator.x"]
    assert (len(x), x[-1]) == (5, FINAL_X[algorithm])


@pytest.mark.parametrize(("option", "annotation", "step", "origin"), [
    ("0.005", "0.0025", 0.005, "--step-size"),
    (None, "0.0025", 0.0025, "SSD annotation org.arm2-cosim.master"),
    (None, None, 0.001, "default"),
])
def test_step_size_option_wins_over_the_ssd_and_the_record_says_so(
        tmp_path: Path, test_fmus: dict[str, Path], option: str | None,
        annotation: str | None, step: float, origin: str) -> None:
    """Pins the same precedence for the communication step, found by mutation testing
    of the same function: ``--step-size``, else the SSD's ``m:Master/@stepSize``, else
    1 ms (docs/orchestrator.md); the record's ``step_size`` and ``step_size_origin``
    say which, and the rows are on that grid (stop time 10 ms)."""
    ssd = _ramp_into_integrator(tmp_path, test_fmus, 0.01,
                                None if annotation is None else f'stepSize="{annotation}"')
    out = tmp_path / "out.csv"
    flags = ["--step-size", option] if option is not None else []
    assert main(["run", str(ssd), "-o", str(out), "-q", *flags]) == 0
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["step_size"] == step
    assert record["step_size_origin"].split(" (")[0] == origin
    assert len(read_csv(str(out))) == round(0.01 / step) + 1


# == 2. the FMI 2.0 default: no declared dependencies = every input ========================

def test_an_output_without_declared_dependencies_is_settled_after_its_input(
        tmp_path: Path, test_fmus: dict[str, Path]) -> None:
    """Pins: an output listed without ``dependencies`` depends directly on every input
    (FMI 2.0), so the master treats its component as direct feedthrough. In the chain
    ramp -> gain (undeclared, y = 2 u) -> amp (CoGain, declared, y = 3 u), listed amp
    first in the SSD, both gains are in the settle order, gain before amp (the
    topological order of the port graph, not the SSD's); with Jacobi (which steps
    everything on the outputs at t) the settle pass still makes each row consistent,
    ``gain.y = 2 ramp.y`` and ``amp.y = 3 gain.y`` at every time stamp
    (docs/orchestrator.md, "Both end with the settle pass"). Were the undeclared output
    read as depending on nothing, ``gain.y`` would lag one step behind ``ramp.y``."""
    folder = _system_folder(tmp_path, test_fmus, "CoRamp", "CoGain", "CoGainUndeclared")
    ssd = write_ssd(folder, [component("ramp", "CoRamp"),
                             component("amp", "CoGain", bindings=inline_parameters({"k": 3.0})),
                             component("gain", "CoGainUndeclared",
                                       bindings=inline_parameters({"k": 2.0}))],
                    [connection("ramp.y", "gain.u"), connection("gain.y", "amp.u")],
                    stop_time=0.5)
    unknown = read_model_description(str(folder / "resources" / "CoGainUndeclared.fmu")).outputs
    assert [u.dependencies for u in unknown] == [None]  # nothing declared
    assert check(ssd).settle_order == ["gain", "amp"]
    recorder = Recorder()
    run_ssp(ssd, RunSettings(step_size=0.1, algorithm="jacobi"), [recorder])
    data = recorder.array()
    assert len(data) == 6
    assert list(data["gain.y"]) == [2.0 * value for value in data["ramp.y"]]
    assert list(data["amp.y"]) == [3.0 * value for value in data["gain.y"]]
    assert data["ramp.y"][-1] == pytest.approx(0.5, abs=1e-12)


def test_an_output_without_declared_dependencies_closes_an_algebraic_loop(
        tmp_path: Path, test_fmus: dict[str, Path]) -> None:
    """Pins: an undeclared output depends on every input, so a feedback loop through it
    and a direct-feedthrough FMU (CoGain declares ``y`` depends on ``u``) is an algebraic
    loop, refused with the loop named port by port from the SSD's first component
    (gain, listed before amp); the same loop through an integrator (``x`` declared to
    depend on no input) is not one."""
    folder = _system_folder(tmp_path, test_fmus, "CoGainUndeclared", "CoGain", "CoIntegrator")
    looped = write_ssd(folder, [component("gain", "CoGainUndeclared"),
                                component("amp", "CoGain")],
                       [connection("gain.y", "amp.u"), connection("amp.y", "gain.u")])
    with pytest.raises(SystemCheckError) as caught:
        check(looped)
    assert caught.value.problems == [
        "algebraic loop (direct feedthrough cycle): gain.u -> gain.y -> amp.u -> amp.y -> "
        "gain.u; declare the real output dependencies in the FMUs' ModelStructure or "
        "break the loop"]
    broken = write_ssd(folder, [component("gain", "CoGainUndeclared"),
                                component("integrator", "CoIntegrator")],
                       [connection("gain.y", "integrator.u"),
                        connection("integrator.x", "gain.u")])
    assert check(broken).settle_order == ["gain"]


def _model_exchange_only(root: ElementTree.Element) -> None:
    co_simulation = root.find("CoSimulation")
    assert co_simulation is not None
    co_simulation.tag = "ModelExchange"
    co_simulation.attrib = {"modelIdentifier": co_simulation.attrib["modelIdentifier"]}


def _zero_unit_factors(root: ElementTree.Element) -> None:
    definitions = root.find("UnitDefinitions")
    assert definitions is not None and [u.get("name") for u in definitions] == ["s"]
    extra = ElementTree.SubElement(definitions, "Unit", name="ms")
    ElementTree.SubElement(extra, "BaseUnit", s="1")
    for unit in definitions:
        base = unit.find("BaseUnit")
        assert base is not None
        base.set("factor", "0")


def test_the_component_loader_refuses_what_it_cannot_couple(
        tmp_path: Path, test_fmus: dict[str, Path]) -> None:
    """Pins two refusals of the same loader (found by mutation testing of it): an FMU
    with a model-exchange interface only is refused as such, and every unit of an FMU's
    UnitDefinitions with a zero factor is named (all of them, not only the first), so
    that no component with unusable units is coupled."""
    folder = _system_folder(tmp_path, test_fmus)
    resources = folder / "resources"
    rewritten_fmu(test_fmus["CoGain"], resources / "MeOnly.fmu", _model_exchange_only)
    rewritten_fmu(test_fmus["CoGain"], resources / "ZeroUnits.fmu", _zero_unit_factors)
    ssd = write_ssd(folder, [component("me", "MeOnly"), component("units", "ZeroUnits")], [])
    with pytest.raises(SystemCheckError) as caught:
        check(ssd)
    problems = [problem.split(": ", 1)[1] for problem in caught.value.problems]
    assert problems == [
        "component 'me': FMU has no co-simulation interface",
        *(f"component 'units': FMU 'ZeroUnits.fmu' UnitDefinitions unit '{unit}': BaseUnit "
          "factor 0.0 must be finite and non-zero" for unit in ("s", "ms"))]


# == 3. the variability of the FMUs' parameters ===============================================

def _slave_classes() -> Iterator[tuple[str, Any]]:
    """Each FMU's slave class, imported in this process (as the builder describes it)."""
    modules = {"QuinticPlanner": "fmus.quintic_planner.QuinticPlanner",
               "BodyTilt": "BodyTilt", "JointMotorRevolute": "JointMotorRevolute",
               "JointMotorPrismatic": "JointMotorPrismatic"}
    assert sorted(modules) == sorted(BUILT)
    for name, module in modules.items():
        yield name, getattr(importlib.import_module(module), name)


def test_every_parameter_of_the_built_fmus_is_fixed(fmu_dir: Path) -> None:
    """Pins: every parameter the four FMUs declare has variability ``fixed`` (the FMUs'
    readme files: "All parameters are fixed (set before initialization)"). The models
    check and use their parameters when initialization ends; ``tunable`` would promise
    a master that a value set during the run takes effect."""
    for name in BUILT:
        md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        parameters = [v for v in md.modelVariables if v.causality == "parameter"]
        assert parameters, name
        assert {v.variability for v in parameters} == {"fixed"}, name


def test_every_parameter_is_declared_fixed_in_process(slave_modules: None) -> None:
    """Pins the same as the test above on the model description the slave classes
    produce in this process (what the builder writes into the FMU; a mutant of the
    shared base ``conforming_slave`` is only visible here)."""
    for name, cls in _slave_classes():
        root = cls(instance_name="pin", resources=None).to_xml()
        variables = root.find("ModelVariables")
        assert variables is not None
        kinds = {v.get("variability") for v in variables if v.get("causality") == "parameter"}
        assert kinds == {"fixed"}, name


def test_inputs_are_continuous_and_only_reals_may_be(slave_modules: None) -> None:
    """Pins the variability of the signals beside that of the parameters (found by
    mutation testing of the same declaration): only a Real may be ``continuous``
    (FMI 2.0), so every Integer, Boolean or String input or output is ``discrete``; every
    Real input is ``continuous`` (a coupling signal that error control compares, see
    orchestrator/adaptive.py), and so are the planner's positions, while its
    ``next_event_time`` is ``discrete`` (it jumps)."""
    not_real = 0
    for name, cls in _slave_classes():
        variables = cls(instance_name="pin", resources=None).to_xml().find("ModelVariables")
        assert variables is not None
        signals = [v for v in variables if v.get("causality") in ("input", "output")]
        for var in signals:
            kind, variability = var[0].tag, var.get("variability")
            if kind != "Real":
                not_real += 1
                assert variability == "discrete", (name, var.get("name"))
            elif var.get("causality") == "input":
                assert variability == "continuous", (name, var.get("name"))
        if name == "QuinticPlanner":
            by_name = {v.get("name"): v.get("variability") for v in signals}
            assert by_name["rotation.q"] == "continuous"
            assert by_name["next_event_time"] == "discrete"
    assert not_real > 0  # the rule for non-Real signals was checked on some


def test_outputs_are_calculated_with_explicit_dependencies_in_process(
        slave_modules: None) -> None:
    """Pins, on the description the slave classes produce in this process (found by
    mutation testing of the declaration; the built-FMU tests of the same facts,
    tests/fmus/common/test_build.py, run the declaration in a builder process that mutation testing
    cannot see): every output is ``initial="calculated"`` (computed from the parameters
    and inputs when initialization ends, so no start value of it can be set) and is
    listed in ``ModelStructure/Outputs`` with an explicit ``dependencies`` attribute, so
    that no FMU of the project relies on the FMI 2.0 default of item 2."""
    for name, cls in _slave_classes():
        root = cls(instance_name="pin", resources=None).to_xml()
        variables = root.find("ModelVariables")
        assert variables is not None
        outputs = [v for v in variables if v.get("causality") == "output"]
        assert outputs and {v.get("initial") for v in outputs} == {"calculated"}, name
        unknowns = root.findall("ModelStructure/Outputs/Unknown")
        assert len(unknowns) == len(outputs), name
        assert all("dependencies" in u.attrib for u in unknowns), name


def _planner(via_times: str = "0 5 10") -> tuple[Any, dict[str, int]]:
    """An in-process QuinticPlanner with three via points on every axis."""
    from fmus.quintic_planner.QuinticPlanner import AXES, QuinticPlanner

    planner = QuinticPlanner(instance_name="pin", resources=None)
    vr = {var.name: ref for ref, var in planner.vars.items()}
    planner.set_string([vr["via_times"]], [via_times])
    planner.set_string([vr[f"{axis}.via"] for axis in AXES], ["0 1 1", "0.3 0.4 0.4",
                                                             "0 0 0.1", "0 0 0"])
    return planner, vr


def test_a_planner_parameter_set_after_initialization_does_not_change_the_plan(
        slave_modules: None) -> None:
    """Pins why the parameters are ``fixed``: the planner builds its plan when
    initialization ends, so a value set afterwards does not reach the outputs (the run
    keeps the via times it started with)."""
    planner, vr = _planner("0 5 10")
    planner.setup_experiment(0.0, 15.0, None)
    planner.enter_initialization_mode()
    planner.exit_initialization_mode()
    planner.set_string([vr["via_times"]], ["0 2 4"])
    planner.do_step(0.0, 1.0)
    assert planner.get_real([vr["next_event_time"]]) == [5.0]


# == 4. the planner's announcement after the last via time =====================================

def test_after_the_last_via_time_the_planner_announces_the_last_via_time(
        slave_modules: None) -> None:
    """Pins the FMU's ``next_event_time`` (fmus/quintic_planner/readme.md): the first via
    time strictly after the current time; once the last via time (10 s) is reached, the
    last via time itself, a value not after the current time, which means "no further
    event". It stays 10 after 10 s (not the current time, not the stop time 15 s)."""
    planner, vr = _planner("0 5 10")
    planner.setup_experiment(0.0, 15.0, None)
    planner.enter_initialization_mode()
    planner.exit_initialization_mode()
    announced = {0.0: planner.get_real([vr["next_event_time"]])[0]}
    t = 0.0
    for h in (2.5, 2.5, 5.0, 2.0, 3.0):
        assert planner.do_step(t, h)
        t += h
        announced[t] = planner.get_real([vr["next_event_time"]])[0]
    assert announced == {0.0: 5.0, 2.5: 5.0, 5.0: 10.0, 10.0: 10.0, 12.0: 10.0, 15.0: 10.0}
    assert all(event <= t for t, event in announced.items() if t >= 10.0)


def test_the_planner_previews_its_outputs_in_initialization_mode(slave_modules: None) -> None:
    """Pins what the planner shows in initialization mode, where the master reads every
    output (docs/orchestrator.md, "Initialization", step 4) before the plan exists (found
    by mutation testing of the output function): the plan at the start time, the same as
    after initialization. Start 2.5 s, rotation 0.25 -> 1 over 0..5 s: half way in time a
    rest-to-rest quintic is half way, q = 0.625, and the next event is 5 s. With
    parameters the plan cannot be built from (3 via times, 2 rotation values) the values
    read 0 and ``next_event_time`` the start time (not after it: no event)."""
    planner, vr = _planner("0 5 10")
    planner.set_string([vr["rotation.via"]], ["0.25 1 1"])
    refs = [vr["rotation.q"], vr["stretch.q"], vr["next_event_time"]]
    planner.setup_experiment(2.5, 15.0, None)
    planner.enter_initialization_mode()
    previewed = planner.get_real(refs)
    assert previewed == pytest.approx([0.625, 0.35, 5.0], rel=1e-12)
    planner.exit_initialization_mode()
    assert planner.get_real(refs) == previewed

    broken, vr = _planner("0 5 10")
    broken.set_string([vr["rotation.via"]], ["0.25 1"])
    broken.setup_experiment(2.5, 15.0, None)
    broken.enter_initialization_mode()
    assert broken.get_real([vr["rotation.q"], vr["stretch.q"], vr["next_event_time"]]) == [
        0.0, 0.0, 2.5]


def test_the_master_hits_the_planner_events_and_none_after_the_last(
        tmp_path: Path, fmu_dir: Path) -> None:
    """Pins the master's use of the announcement: with a 2-s grid, the via times 5 and
    10 s are extra communication points (an event each), and the announcement of the
    last via time after 10 s schedules nothing more: the points are the grid, 5, 10 and
    the stop time 15 s."""
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    shutil.copy(fmu_dir / "QuinticPlanner.fmu", folder / "resources" / "QuinticPlanner.fmu")
    values = {"via_times": "0 5 10", "rotation.via": "0 1 1", "stretch.via": "0.3 0.4 0.4",
              "lateral.via": "0 0 0.1", "vertical.via": "0 0 0"}
    ssd = write_ssd(folder, [component("planner", "QuinticPlanner")], [], stop_time=15.0)
    recorder = Recorder()
    overrides = tuple((f"planner.{name}", value) for name, value in values.items())
    summary = run_ssp(ssd, RunSettings(step_size=2.0, variables=("planner.next_event_time",),
                                        overrides=overrides), [recorder])
    assert [row[0] for row in recorder.rows] == [0.0, 2.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0,
                                                 14.0, 15.0]
    assert summary.event_times == [5.0, 10.0]
    assert [row[1] for row in recorder.rows] == [5.0] * 3 + [10.0] * 7


# == 5. the adaptive step after a rejection ====================================================

class _Scripted(Injected):
    """The estimates of successive attempts (in units of the tolerance), then 0.5."""

    SCRIPT: tuple[float, ...] = ()

    def error_norm(self, small: list[float], big: list[float]) -> float:
        index = len(self.history)
        return self.SCRIPT[index] if index < len(self.SCRIPT) else 0.5


def _sizes_after(script: tuple[float, ...], initial: float, minimum: float = 1e-6
                 ) -> list[tuple[int, str]]:
    class Run(_Scripted):
        SCRIPT = script

    policy, _, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=initial,
                                 minimum=minimum, stop=1.0, policy_class=Run)
    go()
    return [(a.size, a.outcome) for a in policy.history][:len(script) + 1]


@pytest.mark.parametrize(("error", "factor"), [
    (4.0, 0.45),      # 0.9 * 4^(-1/2)
    (1.5625, 0.72),   # 0.9 * 1.5625^(-1/2) = 0.9 / 1.25
    (100.0, 0.2),     # 0.9 * 0.1 = 0.09, below the largest shrink (a fifth)
    (math.inf, 0.2),  # no estimate: the largest shrink
])
def test_the_attempt_after_a_rejection_is_the_controllers_shrink(error: float,
                                                                   factor: float) -> None:
    """Pins the step after a rejection (orchestrator/adaptive.py docstring): the next
    attempt starts at the same time and is ``H * max(0.2, 0.9 * err^(-1/2))`` (safety
    0.9, exponent 1/(p+1) with p = 1, at most a fifth per rejection)."""
    initial = 0.1
    size = to_ticks(initial)
    assert _sizes_after((error,), initial) == [(size, "rejected"),
                                               (round(size * factor), "accepted")]


def test_successive_rejections_shrink_from_the_last_attempt() -> None:
    """Pins that each rejection shrinks the attempt just rejected (not the first one):
    0.1 s rejected with err 4 -> 0.045 s; rejected with err 4 again -> 0.02025 s."""
    assert _sizes_after((4.0, 4.0), 0.1) == [(100_000_000, "rejected"),
                                            (45_000_000, "rejected"),
                                            (20_250_000, "accepted")]


def test_the_shrink_after_a_rejection_stops_at_the_minimum_step() -> None:
    """Pins that the attempt after a rejection is never below the minimum step: 0.01 s
    rejected with err 100 would shrink to 0.002 s, the minimum step 0.005 s is tried."""
    assert _sizes_after((100.0,), 0.01, minimum=0.005) == [(10_000_000, "rejected"),
                                                           (5_000_000, "accepted")]


def test_a_rejection_of_three_ticks_retries_two() -> None:
    """Pins that a retry is at least one tick shorter than the rejected attempt (found by
    mutation testing of the same code): err 1.12 gives 0.9 / sqrt(1.12) = 0.85, and
    round(3 * 0.85) = 3 ticks again, so 2 ticks are tried (and accepted)."""
    class JustAbove(_Scripted):
        SCRIPT = (1.12,)

    policy, _, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=3e-9, minimum=1e-9,
                                 stop=5e-9, policy_class=JustAbove)
    go()
    assert [(a.size, a.outcome) for a in policy.history][:2] == [(3, "rejected"),
                                                                 (2, "accepted")]


@pytest.mark.parametrize(("error", "factor"), [
    (0.25, 1.8),   # 0.9 * 0.25^(-1/2)
    (0.01, 2.0),   # 0.9 * 10 = 9, above the largest growth (doubling)
    (0.0, 2.0),    # an exact step: the largest growth
])
def test_the_attempt_after_an_acceptance_is_the_controllers_growth(error: float,
                                                                   factor: float) -> None:
    """Pins the step after an accepted one (found by mutation testing of the controller,
    whose exponent only showed at err != 1): ``H * min(2, 0.9 * err^(-1/2))``, doubling
    at most, and doubling after an exact step (err = 0)."""
    class Run(_Scripted):
        SCRIPT = (error,)

    policy, _, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=0.05, maximum=0.2,
                                 stop=1.0, policy_class=Run)
    go()
    size = to_ticks(0.05)
    assert [(a.size, a.outcome) for a in policy.history][:2] == [
        (size, "accepted"), (round(size * factor), "accepted")]


def test_a_step_cut_short_by_an_event_keeps_the_pace() -> None:
    """Pins "a step cut short by a limit keeps the pace proposed before it" (the
    controller's docstring; found by mutation testing): the 0.1-s proposal meets an
    event at 0.05 s; that step is accepted with err 0.5, whose factor 0.9 / sqrt(0.5)
    = 1.27 would propose 0.064 s, yet the next attempt is the 0.1 s proposed before."""
    class Run(_Scripted):
        SCRIPT = (0.5,)

    policy, _, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=0.1, stop=1.0,
                                 events=[0.05], policy_class=Run)
    go()
    assert [(a.start, a.size, a.outcome) for a in policy.history][:2] == [
        (0, 50_000_000, "accepted"), (50_000_000, 100_000_000, "accepted")]


class _ClockAnnouncer(Stateful, FakeSlave):
    """Announces its own clock on ``next_event_time``: never after the current time, so
    never an event (docs/orchestrator.md: "not after the current time means no further
    event"), as the planner does once its last via time has passed."""

    def __init__(self, name: str) -> None:
        super().__init__(name, (), (EVENT_OUTPUT,))

    def compute(self) -> None:
        self.out[EVENT_OUTPUT] = self.time


def test_an_announcement_of_the_current_time_is_no_event_for_error_control() -> None:
    """Pins the "no further event" reading of an announcement not after the current
    time inside an attempt too (found by mutation testing of ``advance``, which reads the
    announcements at the midpoint of each attempt): no attempt is restarted, no event is
    hit."""
    slaves, connections = loop(-1.0)
    policy, _, go = adaptive_run([*slaves, _ClockAnnouncer("clock")], connections,
                                 tolerance=1e-3, initial=0.1, stop=1.0,
                                 policy_class=_Scripted)
    summary = go()
    assert summary.event_times == [] and summary.adaptive["event_retries"] == 0
    assert {a.outcome for a in policy.history} == {"accepted"}


def test_an_event_first_announced_inside_an_attempt_restarts_it() -> None:
    """Pins the record of an attempt restarted for an event (found by mutation testing of
    ``advance``): a source announces 0.15 s only 0.06 s ahead, so the 0.2-s attempt from
    0 first sees it at its midpoint 0.1 s; the attempt is recorded as ``event`` with its
    start, its size and no estimate, and is retried up to the event."""
    slaves, connections = loop(-1.0)
    source = SEventSource("src", [0.15], lookahead=0.06)
    policy, _, go = adaptive_run([*slaves, source], connections, tolerance=1e-3,
                                 initial=0.2, maximum=0.2, stop=1.0, policy_class=_Scripted)
    summary = go()
    first, second = policy.history[:2]
    assert (first.start, first.size, first.outcome) == (0, 200_000_000, "event")
    assert math.isnan(first.error)
    assert (second.start, second.size, second.outcome) == (0, 150_000_000, "accepted")
    assert summary.event_times == [0.15]


# == 6. the compare band for negative references ===============================================

def _table(source: str, values: list[float]) -> Table:
    return Table.from_arrays(source, [0.0, 1.0, 2.0, 3.0], {"a": values})


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_relative_band_uses_the_magnitude_of_the_reference(sign: float) -> None:
    """Pins ``|result - reference| <= AbsTol + RelTol * |reference|``: with RelTol 0.25
    and AbsTol 0.5 the band at reference -2 is 1 (as at +2), on both sides of it; the
    mirror image of a comparison (every value negated) gives the same verdict and
    band."""
    reference = _table("ref", [sign * 2.0, sign * 2.0, sign * 4.0, sign * 4.0])
    inside = _table("in", [sign * 3.0, sign * 1.0, sign * 5.5, sign * 2.5])
    edge = float(np.nextafter(3.0, 4.0))
    beyond = _table("beyond", [sign * edge, sign * 1.0, sign * 5.5, sign * 2.5])
    tol = {"rtol": 0.25, "atol": 0.5, "tolerances": False}
    passed = compare(inside, reference, **tol)
    assert passed.passed and list(passed["a"].band) == [1.0, 1.0, 1.5, 1.5]
    assert passed["a"].worst_ratio == 1.0
    failed = compare(beyond, reference, **tol)
    assert not failed.passed and failed["a"].outside == 1 and failed["a"].worst_time == 0.0


def test_orchestrate_compare_accepts_a_negative_reference_within_its_band(
        tmp_path: Path) -> None:
    """Pins the same band through the command line: reference -10, RelTol 0.1, AbsTol
    0: band 1, so -10.75 and -9.25 pass (exit 0) and -11.25 fails (exit 1)."""
    def csv(name: str, value: float) -> Path:
        path = tmp_path / f"{name}.csv"
        path.write_text(f"time,a\n0,{value!r}\n1,{value!r}\n")
        return path

    reference = csv("ref", -10.0)
    flags = ["--rtol", "0.1", "--atol", "0", "--range-tol", "0"]
    assert main(["compare", str(csv("low", -10.75)), str(reference), *flags]) == 0
    assert main(["compare", str(csv("high", -9.25)), str(reference), *flags]) == 0
    assert main(["compare", str(csv("out", -11.25)), str(reference), *flags]) == 1


def test_per_column_tolerances_give_the_same_band(tmp_path: Path) -> None:
    """Pins the per-column form of the same band (found by mutation testing of
    ``compare``): ``tolerance={column: (rtol, atol)}`` or ``[(column, rtol, atol)]``
    with RelTol 0.25 and AbsTol 0.5 gives band 1 at reference -2, whatever the global
    tolerances (0 here); a lone RelTol keeps the global AbsTol."""
    reference = _table("ref", [-2.0, -2.0, -4.0, -4.0])
    result = _table("res", [-3.0, -1.0, -5.5, -2.5])
    zero = {"rtol": 0.0, "atol": 0.0, "tolerances": False}
    for per_column in ({"a": (0.25, 0.5)}, [("a", 0.25, 0.5)]):
        comparison = compare(result, reference, tolerance=per_column, **zero)
        assert comparison.passed and list(comparison["a"].band) == [1.0, 1.0, 1.5, 1.5]
    alone = compare(result, reference, tolerance={"a": 0.25}, rtol=0.0, atol=0.5,
                    tolerances=False)
    assert list(alone["a"].band) == [1.0, 1.0, 1.5, 1.5]


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"rtol": -0.25}, "rtol -0.25 must be a finite number >= 0"),
    ({"atol": -0.5}, "atol -0.5 must be a finite number >= 0"),
    ({"range_tol": -0.125}, "range_tol -0.125 must be a finite number >= 0"),
    ({"tolerance": {"a": -0.25}}, "tolerance of 'a': -0.25 must be a finite number >= 0"),
    ({"tolerance": {"a": (0.25, -0.5)}},
     "tolerance of 'a': -0.5 must be a finite number >= 0"),
])
def test_a_negative_tolerance_is_refused(kwargs: dict[str, Any], message: str) -> None:
    """Pins that a band is never narrowed below zero by a negative tolerance (found by
    mutation testing of ``compare``): a negative RelTol, AbsTol or RangeTol, global or
    per column, is a usage error naming it."""
    reference = _table("ref", [-2.0, -2.0, -4.0, -4.0])
    with pytest.raises(UsageError) as caught:
        compare(reference, reference, tolerances=False, **kwargs)
    assert str(caught.value) == message


def test_a_zero_band_compares_without_numpy_warnings() -> None:
    """Pins that a zero band (RelTol and AbsTol 0) gives ratio 0 where the values are
    equal and inf where they differ, without a numpy warning about the division by
    zero (found by mutation testing of the ratio)."""
    reference = _table("ref", [-2.0, 0.0, -4.0, -4.0])
    result = _table("res", [-2.0, 0.0, -4.5, -4.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        comparison = compare(result, reference, rtol=0.0, atol=0.0, tolerances=False)
    assert comparison["a"].worst_ratio == math.inf and comparison["a"].outside == 1


def test_a_jump_of_the_result_is_compared_on_its_closer_side() -> None:
    """Pins (comparison.py docstring, "Events") that where only the result jumps, the
    reference's single value is compared with the closer of the result's two limits:
    reference -2 at t = 1; column a jumps from -2.5 to -5 (left is closer: deviation
    -0.5), column b from -5 to -2.5 (right is closer); band 1, so both pass."""
    reference = Table.from_arrays("ref", [0.0, 1.0, 2.0], {"a": [-2.0] * 3, "b": [-2.0] * 3})
    result = Table.from_arrays("res", [0.0, 1.0, 1.0, 2.0],
                               {"a": [-2.0, -2.5, -5.0, -2.0], "b": [-2.0, -5.0, -2.5, -2.0]})
    comparison = compare(result, reference, rtol=0.25, atol=0.5, tolerances=False)
    assert comparison.passed
    assert list(comparison["a"].deviation) == [0.0, -0.5, 0.0]
    assert list(comparison["b"].deviation) == [0.0, -0.5, 0.0]
