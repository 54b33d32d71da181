"""The per-step hot paths written out for speed compute exactly what the plain code does.

* ``JointDrive.advance`` runs the servo loop with the state in locals and the linear
  law of ``JointDrive.control`` inlined for the samples at which it is applied as is;
  :func:`plain_advance` is the loop written plainly (``control`` at every sample,
  ``ExactStepper.step``/``step_varying`` between samples). Bit for bit equal, with the
  governor engaging, loads with rates, 10-ms steps, fragments and float host time.
* ``BodyTiltModel.integrate`` inlines ``derivatives``; :func:`plain_integrate` is the
  textbook RK4 over ``derivatives`` and ``joint_moment``.
* ``ConformingSlave.get_real``/``set_real`` look the Real variables up in their own table;
  values and refusals are pythonfmu's.
* A Jacobi step reads after ``doStep`` only the outputs that settle does not read
  again before they are used (``reread_by_settle``); results are those of reading all.
"""

from __future__ import annotations

import copy
import ctypes
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from pythonfmu import Fmi2Slave

import orchestrator
from fmus.body_tilt.body_tilt_model import (
    ArmInputs,
    BodyParameters,
    BodyTiltModel,
    JointSample,
    arm_function,
    cross_function,
    derivatives,
    joint_moment,
    moment_function,
    substeps,
)
from fmus.body_tilt.BodyTilt import BodyTilt
from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters
from orchestrator import master as master_module
from orchestrator import run as run_module
from orchestrator import teardown
from orchestrator.policies import reread_by_settle
from tests.orchestrator.test_master import run as run_fakes
from tests.orchestrator.test_teardown_stress import _pystate_offset
from tests.support.cfmus import build_c_fmu, compiler
from tests.support.fakes import Counter, Feedthrough, Integrator, build_system, connect
from tests.support.fmu_harness import open_slaves

ROTATION = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)
STRETCH = MotorParameters(P=5.3125e-4, Q=19.6 * 2.5e-3, K_M=1.0, K_a=0.5, R=1.0, L=0.1,
                          k=2.5e-3)


# == the drive ====================================================================

def plain_advance(drive: JointDrive, t: float, h: float, ref: Reference, tau_load: float,
                  tau_rate: float, tau_acc: float) -> None:
    """JointDrive.advance in servo mode, written plainly."""
    start, t_end = drive.grid.span(t, h)
    if ref.t0 == t:
        ref.t0 = start
    eps = 1e-9 * drive.control_period
    now = start
    varying = bool(tau_rate or tau_acc)
    tau_now, load_now, rate_now = tau_load, drive.params.Q + tau_load, tau_rate
    while now < t_end - eps:
        if varying:
            offset = now - start
            tau_now = tau_load + offset * (tau_rate + 0.5 * offset * tau_acc)
            load_now = drive.params.Q + tau_now
            rate_now = tau_rate + offset * tau_acc
        next_sample = drive.t_start + drive.samples_done * drive.control_period
        if next_sample <= now + eps:
            drive._peaks(drive.u_applied, drive.x[2])  # the hold that ends here
            if not drive.perfect_sensors:
                drive.measure()
            drive.u_applied = drive.control(now, ref, tau_now)
            drive._peaks(drive.u_applied, drive.x[2])  # the hold that starts here
            drive.samples_done += 1
            drive.sample_time, drive.sample_current = now, drive.x[2]
            next_sample = drive.t_start + drive.samples_done * drive.control_period
        until = min(next_sample, t_end)
        if until - now > eps:
            drive._account(drive.x, drive.u_applied, load_now, rate_now if varying else 0.0,
                           tau_acc if varying else 0.0, until - now)
            for who, voltage in ((drive, drive.u_applied),
                                 (drive.governor, drive.governor.voltage)):
                if who is drive.governor and not drive.governor.active:
                    continue
                # The virtual motor is the controller's model.
                stepper = drive.model_stepper if who is drive.governor else drive.stepper
                if varying:
                    who.x = stepper.step_varying(who.x, voltage, load_now, rate_now,
                                                 tau_acc, until - now)
                else:
                    who.x = stepper.step(who.x, (voltage, load_now), until - now)
        now = until
    drive._peaks(drive.u_applied, drive.x[2])
    drive.now = t_end
    drive._follow_temperature(t_end)


def drive_state(drive: JointDrive) -> tuple:
    monitors = tuple((m.saturated, m.closed_time, m.since, m.peak_error, tuple(m.events))
                     for m in (drive.monitor, drive.regeneration, drive.following))
    return (*drive.x, drive.u_applied, drive.integral, drive.samples_done, drive.now,
            drive.sample_time, drive.sample_current, drive.governor.active,
            *drive.governor.x, drive.governor.voltage, monitors, drive.peak_voltage,
            drive.peak_current, drive.peak_power, drive.energy_in, drive.energy_i2,
            drive.energy_iw, drive.energy_load, drive.energy_copper, drive.temperature,
            drive.params.R, drive.resistance_updates)


def quintic_reference(t: float, amplitude: float) -> Reference:
    """A 1-s quintic rest-to-rest move of ``amplitude`` started at 0, with snap and crackle."""
    s = min(max(t, 0.0), 1.0)
    a = amplitude
    return Reference(a * (10 * s**3 - 15 * s**4 + 6 * s**5),
                     a * (30 * s**2 - 60 * s**3 + 30 * s**4),
                     a * (60 * s - 180 * s**2 + 120 * s**3), a * (60 - 360 * s + 360 * s**2),
                     t, a * (-360 + 720 * s), a * 720.0)


def drive_pair(params: MotorParameters, u_max: float,
               **sensors: object) -> tuple[JointDrive, JointDrive]:
    # Regeneration (the default strategy) beyond a window of 1 mrad of the motor angle.
    drive = JointDrive(params, mode=1, u_max=u_max, bandwidth=50.0, control_period=1e-3,
                       window=1e-3 * params.k, **sensors)
    drive.hold_at_rest(0.2)
    return drive, copy.deepcopy(drive)


#: Sensors and a controller that does not know the plant: a coarse encoder, a noisy
#: current sensor and a model with 20 % more inertia and 10 % less resistance.
REALISTIC = {"encoder_resolution": 3.8e-4, "current_noise": 0.02, "noise_seed": 7,
             "controller": MotorParameters(P=1.2 * 1.105, Q=0.0, K_M=1.0, K_a=0.5, R=0.9,
                                           L=0.1, k=1.0),
             # a winding that heats fast, so that the resistance follows within the test
             "r_th": 2.0, "tau_th": 0.5, "alpha_r": 3.93e-3, "t_max": 300.0,
             "i_max": 5.0}


@pytest.mark.parametrize(("params", "amplitude", "u_max", "sensors"), [
    (ROTATION, 0.5, 24.0, {}),   # feasible throughout: the inlined law at every sample
    (ROTATION, 3.0, 6.0, {}),    # saturates: the governor takes over and hands back
    (STRETCH, 0.15, 8.0, {}),    # a gravity load (Q) and a load with rate and curvature
    (ROTATION, 0.5, 24.0, REALISTIC),  # sensors and a model: measured once per sample
    (ROTATION, 3.0, 6.0, REALISTIC),   # ... and the virtual motor on the model
])
@pytest.mark.parametrize("host", ["ticks_10ms", "float_10ms", "fragments"])
def test_drive_loop_is_the_plain_loop_bit_for_bit(params: MotorParameters, amplitude: float,
                                                  u_max: float, sensors: dict,
                                                  host: str) -> None:
    fast, plain = drive_pair(params, u_max, **sensors)
    if host == "ticks_10ms":
        steps = [0.01] * 150
        instants = [k * 10**7 / 1e9 for k in range(150)]
    elif host == "float_10ms":
        steps, instants, t = [0.01] * 150, [], 0.0
        for h in steps:
            instants.append(t)
            t += h
    else:  # steps that cut the control period: 0.7, 2.3, 10 ms in turn
        steps = [7e-4, 2.3e-3, 1e-2] * 50
        instants = list(np.cumsum([0.0] + steps[:-1]))
    governed = False
    for t, h in zip(instants, steps):
        load, rate, acc = 0.2 + 0.3 * math.sin(2 * t), 0.6 * math.cos(2 * t), -1.2 * math.sin(2 * t)
        fast.advance(t, h, 0.0, quintic_reference(t, amplitude), load, rate, acc)
        plain_advance(plain, t, h, quintic_reference(t, amplitude), load, rate, acc)
        assert drive_state(fast) == drive_state(plain), f"t = {t}"
        governed = governed or fast.governor.active
    assert governed == (u_max < 24.0)  # the saturating cases did exercise the governor
    if sensors:  # ... and the resistance did follow the winding temperature
        assert fast.resistance_updates > 10


def test_drive_loop_without_load_rate_is_the_plain_loop() -> None:
    fast, plain = drive_pair(ROTATION, 6.0)
    for k in range(200):
        t = k * 0.01
        fast.advance(t, 0.01, 0.0, quintic_reference(t, 3.0), 0.2, 0.0, 0.0)
        plain_advance(plain, t, 0.01, quintic_reference(t, 3.0), 0.2, 0.0, 0.0)
        assert drive_state(fast) == drive_state(plain)


# == the body =====================================================================

BODY = BodyParameters()  # the defaults: arm2's body


def plain_integrate(model: BodyTiltModel, h: float, joints: tuple, jerks: tuple,
                    vertical: tuple = (0.0, 0.0, 0.0)) -> tuple:
    """Textbook RK4 over ``derivatives`` with the joints extrapolated with constant jerk
    (the arm's share of inertia, its rate and stiffness from ``arm_function`` about the
    line and ``cross_function`` across it, along the same motion; the vertical joint
    with constant acceleration, as ``integrate`` extrapolates it)."""
    (th, thd, thdd), (st, std, stdd), (la, lad, ladd) = joints
    ve, ved, vedd = vertical
    jt, js, jl = jerks
    count, dt = substeps(h, model.step_length())
    terms, across = arm_function(BODY), cross_function(BODY)

    def motion(tau: float) -> tuple[float, ...]:
        return (th + tau * (thd + tau * (0.5 * thdd + tau * jt / 6.0)),
                thd + tau * (thdd + 0.5 * tau * jt), thdd + tau * jt,
                st + tau * (std + tau * (0.5 * stdd + tau * js / 6.0)),
                std + tau * (stdd + 0.5 * tau * js), stdd + tau * js,
                la + tau * (lad + tau * (0.5 * ladd + tau * jl / 6.0)),
                lad + tau * (ladd + 0.5 * tau * jl), ladd + tau * jl)

    def rates(y: tuple, tau: float) -> tuple:
        q, qd, qdd, s, sd, sdd, lq, lqd, lqdd = motion(tau)
        roll = terms(q, qd, s, sd, lq, lqd)
        pitch_moment, pitch_inertia, pitch_rate = across(
            q, qd, qdd, s, sd, sdd, ve + tau * (ved + 0.5 * tau * vedd), ved + tau * vedd,
            vedd)
        moments = (joint_moment(BODY, q, qd, qdd, s, sd, sdd, lq, lqdd) - model.m_trim,
                   pitch_moment - model.m_trim_pitch)
        return derivatives(BODY, y, moments, roll, (pitch_inertia, pitch_rate, roll[2]))

    y = model.state
    for k in range(count):
        tau = k * dt
        mid = tau + 0.5 * dt
        k1 = rates(y, tau)
        k2 = rates(tuple(a + 0.5 * dt * b for a, b in zip(y, k1)), mid)
        k3 = rates(tuple(a + 0.5 * dt * b for a, b in zip(y, k2)), mid)
        k4 = rates(tuple(a + dt * b for a, b in zip(y, k3)), tau + dt)
        y = tuple(a + dt / 6.0 * (b1 + 2.0 * (b2 + b3) + b4)
                  for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))
    return y


@pytest.mark.parametrize("jerks", [(0.0, 0.0, 0.0), (0.4, -0.2, 0.05)])
def test_body_integration_is_textbook_rk4(jerks: tuple) -> None:
    arm = ArmInputs(JointSample(0.3, 0.0, 0.0), JointSample(0.4, 0.0, 0.0),
                    JointSample(0.01, 0.0, 0.0), JointSample(-0.1, 0.0, 0.0))
    model = BodyTiltModel.trimmed(BODY, arm, 1e-3)
    reference = copy.deepcopy(model)
    for k in range(40):
        joints = ((0.3 + 0.01 * k, 0.5, -0.2), (0.4 - 0.002 * k, -0.1, 0.3), (0.01, 0.02, 0.1))
        vertical = (-0.1 + 0.001 * k, 0.1, 0.05)  # the hand moving along the line
        expected = plain_integrate(reference, 0.01, joints, jerks, vertical)
        reference.state = expected
        model.integrate(0.01, *joints, jerks=jerks, vertical=vertical)
        assert model.state == expected
    assert model.phi != 0.0 and model.psi != 0.0  # the arm's motion moved the body


# == the FMU base's Real accessors ======================================================

@pytest.fixture
def body_slave() -> BodyTilt:
    """A body in initialization mode (FMI 2.0 allows no fmi2Get before it)."""
    slave = BodyTilt(instance_name="accessors", resources=None)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    return slave


def refs_by_name(slave: Fmi2Slave) -> dict[str, int]:
    return {var.name: vr for vr, var in slave.vars.items()}


def test_get_real_returns_what_pythonfmu_returns(body_slave: BodyTilt) -> None:
    vr = refs_by_name(body_slave)
    body_slave.set_real([vr["rotation.q"], vr["stretch.q"]], [0.25, 0.45])
    reals = [ref for ref, var in body_slave.vars.items() if type(var).__name__ == "Real"]
    assert body_slave.get_real(reals) == Fmi2Slave.get_real(body_slave, reals)
    assert body_slave.get_real([vr["rotation.q"], vr["stretch.q"]]) == [0.25, 0.45]
    assert body_slave.rotation_q == 0.25 and body_slave.stretch_q == 0.45


def test_real_accessors_refuse_as_pythonfmu_does(body_slave: BodyTilt, slave_modules) -> None:
    from JointMotorRevolute import JointMotorRevolute

    vr = refs_by_name(body_slave)
    joint = JointMotorRevolute(instance_name="accessors", resources=None)
    joint.setup_experiment(0.0, None, None)
    joint.enter_initialization_mode()
    mode = refs_by_name(joint)["mode"]  # an Integer
    for call in (lambda s: Fmi2Slave.get_real(s, [mode]), lambda s: s.get_real([mode]),
                 lambda s: Fmi2Slave.set_real(s, [mode], [1.0]),
                 lambda s: s.set_real([mode], [1.0])):
        with pytest.raises(TypeError, match="not of type Real"):
            call(joint)
    assert joint.mode == 1
    with pytest.raises(KeyError):
        body_slave.get_real([max(body_slave.vars) + 1])
    output = vr["tilt"]
    with pytest.raises(TypeError):  # an output has no setter
        Fmi2Slave.set_real(body_slave, [output], [1.0])
    with pytest.raises(TypeError):
        body_slave.set_real([output], [1.0])


def test_a_getters_own_key_error_is_not_swallowed(body_slave: BodyTilt) -> None:
    vr = refs_by_name(body_slave)

    def broken() -> float:
        raise KeyError("inside the model")

    body_slave._real_getters[vr["rotation.q"]] = broken
    with pytest.raises(KeyError, match="inside the model"):
        body_slave.get_real([vr["rotation.q"]])


class CountingTable(dict):
    """A getter/setter table that counts its lookups."""

    lookups = 0

    def __getitem__(self, key: int):
        self.lookups += 1
        return super().__getitem__(key)


def test_real_accessors_look_a_list_up_once_and_serve_the_present_values(
        body_slave: BodyTilt) -> None:
    """get_real/set_real keep the getters (setters) of each list of references a host
    passes: the same list again looks nothing up and reads (writes) the values of now;
    past ACCESS_PLANS lists the others are looked up per call, with the same values."""
    import sys

    plans = sys.modules[type(body_slave).__mro__[1].__module__].ACCESS_PLANS
    vr = refs_by_name(body_slave)
    getters = body_slave._real_getters = CountingTable(body_slave._real_getters)
    setters = body_slave._real_setters = CountingTable(body_slave._real_setters)
    reads = [vr["rotation.q"], vr["end.x"], vr["stretch.q"], vr["end.x"]]
    writes = [vr["rotation.q"], vr["stretch.q"]]
    for values in ([0.25, 0.45], [0.7, 0.4]):
        body_slave.set_real(writes, values)
        assert body_slave.get_real(reads) == Fmi2Slave.get_real(body_slave, reads)
        assert body_slave.get_real(reads)[0::2] == values
    assert (getters.lookups, setters.lookups) == (len(reads), len(writes))
    reals = [ref for ref, var in body_slave.vars.items() if type(var).__name__ == "Real"]
    for ref in reals[:plans + 5]:
        assert body_slave.get_real([ref]) == Fmi2Slave.get_real(body_slave, [ref])
    assert len(body_slave._real_reads) == plans
    before = getters.lookups
    assert body_slave.get_real([reals[plans + 1]]) == Fmi2Slave.get_real(body_slave,
                                                                         [reals[plans + 1]])
    assert getters.lookups == before + 1  # not kept: looked up again


# == reads after a Jacobi step =====================================================

def test_settle_rereads_the_first_feedthrough_component_nobody_before_uses() -> None:
    """x (state) -> f (feedthrough) -> g (feedthrough) -> y (state) -> x: settle [f, g].
    f's and g's consumers all come after them in settle (or are not in it)."""
    x, y = Integrator("x"), Integrator("y")
    f, g = Feedthrough("f"), Feedthrough("g")
    system = build_system([x, f, g, y], [connect("x.x", "f.u"), connect("f.y", "g.u"),
                                         connect("g.y", "y.u"), connect("y.x", "x.u")])
    assert system.settle_order == ["f", "g"]
    assert reread_by_settle(system) == {"f", "g"}


def test_settle_does_not_reread_what_an_earlier_settle_component_uses() -> None:
    """settle [f, g, f] as arm2's [body, drives, body]: g's outputs reach f before g is
    settled, so g must be read after the step; f's reach only g."""
    f, g = Feedthrough("f"), Feedthrough("g")
    system = build_system([f, g], [connect("f.y", "g.u"), connect("g.y", "f.u")],
                          settle_order=["f", "g", "f"])
    assert reread_by_settle(system) == {"f"}
    own = Feedthrough("own")
    loop = build_system([own], [connect("own.y", "own.u")], settle_order=["own"])
    assert reread_by_settle(loop) == frozenset()  # it uses its own outputs first


def test_jacobi_reads_fewer_and_records_the_same() -> None:
    def system() -> tuple[list, list]:
        c, x = Counter("c"), Integrator("x", x0=1.0)
        f, g = Feedthrough("f", gain=2.0, bias=0.5), Feedthrough("g", gain=-1.0)
        return [c, x, f, g], [connect("c.y", "x.u"), connect("x.x", "f.u"),
                              connect("f.y", "g.u")]

    calls: list = []
    slaves, connections = system()
    for slave in slaves:
        slave.calls = calls
    log, _ = run_fakes(slaves, connections, algorithm="jacobi", stop=1.0, step=0.1)
    gets = sum(1 for _, call in calls if call == "get")
    full_calls: list = []
    full_slaves, connections = system()
    for slave in full_slaves:
        slave.calls = full_calls
    original = master_module.reread_by_settle
    master_module.reread_by_settle = lambda system: frozenset()
    try:
        full_log, _ = run_fakes(full_slaves, connections, algorithm="jacobi", stop=1.0,
                                step=0.1)
    finally:
        master_module.reread_by_settle = original
    assert log.rows == full_log.rows
    assert sum(1 for _, call in full_calls if call == "get") - gets == 2 * 10


def test_arm2_results_do_not_depend_on_the_skipped_reads(monkeypatch: pytest.MonkeyPatch,
                                                         arm2_ssp: Path) -> None:
    system = run_module.check(arm2_ssp)
    # Which components settle, and in what order, follows from the declared
    # dependencies of the body's loads and the drives' accelerations (they changed with
    # the whole arm's loads); what matters here is that some post-step reads are
    # skipped and that skipping them changes nothing.
    skipped_reads = reread_by_settle(system)
    assert skipped_reads and skipped_reads <= set(system.settle_order)
    skipped = orchestrator.simulate(arm2_ssp, stop_time=0.3)
    monkeypatch.setattr(master_module, "reread_by_settle", lambda system: frozenset())
    everything = orchestrator.simulate(arm2_ssp, stop_time=0.3)
    assert skipped.columns == everything.columns
    assert np.array_equal(skipped.values, everything.values)


# == Exact answers for the hot paths and for orchestrator.teardown ================================
# Tests written for the survivors of the mutation run of the hot paths and of
# ``orchestrator.teardown`` (docs/testing.md, "The whole scope").
#
# ``orchestrator.teardown`` is otherwise exercised in child processes only
# (``tests/orchestrator/test_teardown_stress.py``), which mutmut does not map to the mutated
# functions; here it runs in-process.


# == orchestrator.teardown =========================================================


def test_mapped_libraries_split_six_fields_and_keep_undecodable_paths(tmp_path: Path) -> None:
    """The path is the sixth field and may hold spaces, even at its end (only the line
    break is stripped); a path that is not UTF-8 is kept (as surrogates) instead of
    stopping the scan; a line without a path is skipped, not the end of the scan."""
    maps = tmp_path / "maps"
    maps.write_bytes(
        b"7f30-7f31 r--p 00000000 00:2a 113 /tmp/my dir/Model.so (deleted)\n"
        b"7f60-7f61 rw-p 00000000 00:00 0\n"
        b"7f40-7f41 r--p 00000000 08:01 7 /tmp/\xff/libz.so.1\n"
        b"7f50-7f51 r--p 00000000 08:01 8 /tmp/trailing.so \n"
        b"7f51-7f52 r--p 00000000 08:01 9 /tmp/lib.soX\n")
    assert teardown.mapped_libraries(str(maps)) == [
        "/tmp/my dir/Model.so", "/tmp/\udcff/libz.so.1", "/tmp/trailing.so ", "/tmp/lib.soX"]


def _pystate(path: str, offset: int) -> bytes:
    """The 16 bytes of ``pyState`` of the mapped library ``path``."""
    with open("/proc/self/maps", encoding="utf-8", errors="surrogateescape") as maps:
        for line in maps:
            fields = line.split(None, 5)
            if (len(fields) == 6 and int(fields[2], 16) == 0
                    and fields[5].rstrip("\n").removesuffix(" (deleted)") == path):
                return ctypes.string_at(int(fields[0].split("-")[0], 16) + offset, 16)
    raise AssertionError(f"{path} is not mapped")


@pytest.mark.skipif(compiler() is None, reason="needs Linux and a C compiler")
def test_release_calls_the_export_of_loaded_pythonfmu_libraries_only(
        fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Of a path that is not loaded, a library without the exports (libm), an FMI
    binary that is not PythonFMU's (CStatus: fmi2Instantiate only) and two loaded
    PythonFMU binaries, only the last two are released: their ``pyState`` goes from
    set to empty. The call is harmless with the instances alive (module docstring)."""
    offset = int(_pystate_offset(), 16)
    libm = ctypes.CDLL("libm.so.6")._name
    build_c_fmu(tmp_path)
    c_binary = str(tmp_path / "cstatus_build" / "binaries" / "linux64" / "CStatus.so")
    c_library = ctypes.CDLL(c_binary)  # loaded while the scan runs
    assert hasattr(c_library, teardown.FMI_EXPORT)
    assert not hasattr(c_library, teardown.RELEASE)
    with open_slaves(fmu_dir / "QuinticPlanner.fmu") as (planner,), \
            open_slaves(fmu_dir / "BodyTilt.fmu") as (body,):
        binaries = []
        for slave in (planner, body):
            slave.start()
            slave.run(0, 2)
            binaries.append(slave.fmu.dll._name)
            assert binaries[-1] in teardown.mapped_libraries()
            assert _pystate(binaries[-1], offset) != bytes(16)
        monkeypatch.setattr(teardown, "mapped_libraries",
                            lambda: ["/nonexistent/libnothing.so", libm, c_binary, *binaries])
        assert teardown.release_pythonfmu_states() == 2
        assert [_pystate(binary, offset) for binary in binaries] == [bytes(16)] * 2
        assert teardown.release_pythonfmu_states() == 2  # empty already: harmless
        planner.run(2, 2)
        body.run(2, 2)


def test_release_does_nothing_off_linux_or_without_the_maps(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def unreadable() -> list[str]:
        raise FileNotFoundError("/proc/self/maps")

    monkeypatch.setattr(teardown, "mapped_libraries", unreadable)
    assert teardown.release_pythonfmu_states() == 0  # and does not raise
    monkeypatch.setattr(teardown, "mapped_libraries", lambda: pytest.fail("scanned"))
    monkeypatch.setattr(sys, "platform", "darwin")
    assert teardown.release_pythonfmu_states() == 0


def test_install_registers_the_release_once(monkeypatch: pytest.MonkeyPatch) -> None:
    registered: list = []
    monkeypatch.setattr(teardown.atexit, "register", registered.append)
    monkeypatch.setattr(teardown, "_installed", False)
    teardown.install()
    teardown.install()
    assert registered == [teardown.release_pythonfmu_states]
    assert teardown._installed is True


def test_release_gives_back_the_reference_it_took(fmu_dir: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Each library the scan opens with RTLD_NOLOAD is closed again (dlclose of its own
    handle), found or not."""
    closed: list = []
    opened: list = []
    import _ctypes

    real_open, real_close = ctypes.CDLL, _ctypes.dlclose

    def recording_open(path: str, mode: int) -> ctypes.CDLL:
        assert mode == os.RTLD_NOLOAD
        library = real_open(path, mode=mode)
        opened.append(library._handle)
        return library

    def recording_close(handle: int) -> None:
        closed.append(handle)
        real_close(handle)

    libm = ctypes.CDLL("libm.so.6")._name
    with open_slaves(fmu_dir / "QuinticPlanner.fmu") as (slave,):
        slave.start()
        binary = slave.fmu.dll._name
        with monkeypatch.context() as patch:
            patch.setattr(ctypes, "CDLL", recording_open)
            patch.setattr(_ctypes, "dlclose", recording_close)
            patch.setattr(teardown, "mapped_libraries", lambda: [libm, binary])
            assert teardown.release_pythonfmu_states() == 1
        assert len(opened) == 2 and closed == opened

        def failing_close(handle: int) -> None:
            raise OSError("dlclose")

        with monkeypatch.context() as patch:  # a failed dlclose: released all the same
            patch.setattr(_ctypes, "dlclose", failing_close)
            patch.setattr(teardown, "mapped_libraries", lambda: [libm, binary])
            assert teardown.release_pythonfmu_states() == 1


# == reads after a Jacobi step =====================================================

def test_reread_looks_past_a_repeated_component_and_at_one_without_consumers() -> None:
    """settle [f, g, f, h]: the repeat of f is skipped and h after it still judged. g
    and h feed nothing (h has no connection at all); f feeds only g, which is settled
    after f: all three are re-read by settle."""
    f, g, h = Feedthrough("f"), Feedthrough("g"), Feedthrough("h")
    system = build_system([f, g, h], [connect("f.y", "g.u")],
                          settle_order=["f", "g", "f", "h"])
    assert reread_by_settle(system) == {"f", "g", "h"}
    # g feeding f (settled before g): g's post-step values are used, so g is read.
    system = build_system([f, g, h], [connect("g.y", "f.u")],
                          settle_order=["f", "g", "f", "h"])
    assert reread_by_settle(system) == {"f", "h"}


# == the drive ====================================================================

def stepper_state(drive: JointDrive) -> tuple:
    """Keys of the stepper's four caches in LRU order, and its computation counters."""
    s = drive.stepper
    return (list(s._periods), list(s._fragments), list(s._ramp_periods),
            list(s._ramp_fragments), s.exponentials, s.closed_forms, s.ramps)


@pytest.mark.parametrize(("params", "amplitude", "u_max"), [(ROTATION, 3.0, 6.0),
                                                            (STRETCH, 0.15, 8.0)])
def test_drive_loop_leaves_the_caches_as_the_plain_loop(params: MotorParameters,
                                                        amplitude: float, u_max: float) -> None:
    """The loop looks whole periods up in the stepper's caches itself: it must move each
    hit to the end as ExactStepper does (the LRU order decides what a full cache
    evicts), and compute exactly the holds the plain loop has the stepper compute.
    The servo loop's whole periods are all one key (the grid snaps the instants); a
    2-ms hold asked for before each step (as a voltage-mode step would) is a second
    entry, so that the order is tested. Float host time and fragments."""
    fast, plain = drive_pair(params, u_max)
    t = 0.0
    for h in [0.01] * 60 + [7e-4, 2.3e-3, 1e-2] * 20 + [0.01] * 40:
        for drive in (fast, plain):
            drive.stepper.matrices(2e-3)
            drive.stepper.ramp(2e-3)
        load, rate = 0.2 + 0.3 * math.sin(2 * t), 0.6 * math.cos(2 * t)
        fast.advance(t, h, 0.0, quintic_reference(t, amplitude), load, rate, -0.3)
        plain_advance(plain, t, h, quintic_reference(t, amplitude), load, rate, -0.3)
        assert stepper_state(fast) == stepper_state(plain), f"t = {t}"
        assert drive_state(fast) == drive_state(plain), f"t = {t}"
        t += h
    assert list(fast.stepper._periods) == [0.002, 0.001]
    assert list(fast.stepper._ramp_periods) == [0.002, 0.001]


def test_period_key_is_the_whole_period_cache_key_of_the_entry() -> None:
    drive = JointDrive(ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3)
    stepper = drive.stepper
    whole = 1e-3 + 3e-16  # a whole period (within the grid's tolerance), key 0.001
    hold, columns = stepper.matrices(whole), stepper.ramp(whole)
    assert stepper.period_key(whole, hold) == 0.001
    assert stepper.period_key(1e-3, columns) == 0.001
    assert stepper.period_key(1e-3, stepper.matrices(2e-3)) is None  # another entry
    fragment = 3e-4
    assert stepper.period_key(fragment, stepper.matrices(fragment)) is None
    assert stepper.period_key(fragment, stepper.ramp(fragment)) is None
    forms = stepper.energy(whole)
    assert stepper.period_key(1e-3, forms) == 0.001
    assert stepper.period_key(fragment, stepper.energy(fragment)) is None
    kept_holds, kept_ramps, kept_forms = stepper.period_caches()
    assert kept_holds is stepper._periods and kept_ramps is stepper._ramp_periods
    assert kept_forms is stepper._energy_periods
    assert list(kept_holds) == [0.001, 0.002] and list(kept_ramps) == [0.001]
    assert list(kept_forms) == [0.001]


# == the body's moment ===============================================================

def complex_moment(params: BodyParameters, theta2: float, theta2_d: float, theta2_dd: float,
                   d3: float, d3_d: float, d3_dd: float, d1: float, d1_dd: float) -> float:
    """ΣM from the positions written as one complex number per mass, z + i x =
    (z_base + d1 − i h_base) + r e^{iθ}, differentiated as such:
    (z + i x)'' = d1'' + (r'' + 2 i r' θ' + i r θ'' − r θ'²) e^{iθ}; less the moment
    m_arm l_arm²/12 θ2'' that arm 2, a uniform rod, takes to turn about its centre."""
    turn = complex(math.cos(theta2), math.sin(theta2))
    total = 0.0
    for mass, r in ((params.m_arm, d3 - 0.5 * params.l_arm), (params.m_hand, d3)):
        p = complex(params.z_base + d1, -params.h_base) + r * turn
        pdd = d1_dd + complex(d3_dd - r * theta2_d**2, 2 * d3_d * theta2_d + r * theta2_dd) * turn
        x, z, xdd, zdd = p.imag, p.real, pdd.imag, pdd.real
        total += mass * (x * zdd - z * (xdd + params.g))
    return total - params.m_arm * params.l_arm**2 / 12.0 * theta2_dd


@pytest.mark.parametrize("params", [
    BodyParameters(),
    BodyParameters(m_arm=2.0, m_hand=0.7, g=9.0, l_arm=0.3, h_base=0.25, z_base=0.06),
])
def test_joint_moment_is_the_complex_form(params: BodyParameters) -> None:
    """Every argument and parameter with its own effect (rates and accelerations of all
    three joints non-zero). The forms round differently; in these cases they agree to
    the last bit (measured 0): bound 8 ulps of the moment's scale (~100 N·m)."""
    cases = [(0.3, 0.8, 0.5, 0.42, 0.1, -0.3, 0.05, 0.6),
             (2.4, -1.7, 3.0, 0.31, -0.4, 0.9, -0.12, -2.0),
             (-0.9, 0.2, -4.0, 0.5, 0.05, 0.02, 0.2, 0.1)]
    for args in cases:
        expected = complex_moment(params, *args)
        scale = (params.m_arm + params.m_hand) * (1.0 + params.g) * 4.0
        assert abs(joint_moment(params, *args) - expected) <= 8 * math.ulp(scale), args
        assert moment_function(params)(*args) == joint_moment(params, *args)


@pytest.mark.parametrize("jerks", [(0.4, 0.0, 0.0), (0.0, -0.2, 0.0), (0.0, 0.0, 0.05)])
def test_a_single_joints_jerk_takes_the_jerk_extrapolation(jerks: tuple) -> None:
    """The constant-jerk branch is chosen when any one joint has a jerk (the textbook
    RK4 above with that jerk, bit for bit)."""
    arm = ArmInputs(JointSample(0.3, 0.0, 0.0), JointSample(0.4, 0.0, 0.0),
                    JointSample(0.01, 0.0, 0.0), JointSample(-0.1, 0.0, 0.0))
    model = BodyTiltModel.trimmed(BODY, arm, 1e-3)
    joints = ((0.3, 0.5, -0.2), (0.4, -0.1, 0.3), (0.01, 0.02, 0.1))
    expected = plain_integrate(copy.deepcopy(model), 0.01, joints, jerks)
    model.integrate(0.01, *joints, jerks=jerks)
    assert model.state == expected
    assert expected != plain_integrate(copy.deepcopy(model), 0.01, joints, (0.0, 0.0, 0.0))


# == the FMU base's Real tables ======================================================

def test_real_tables_hold_every_real_variable_and_only_those(slave_modules) -> None:
    """Every Real variable's getter, every settable one's setter (parameters and
    inputs), nothing of another type (the drive's Integer ``mode``)."""
    from JointMotorRevolute import JointMotorRevolute

    slave = JointMotorRevolute(instance_name="tables", resources=None)
    reals = {vr: var for vr, var in slave.vars.items() if type(var).__name__ == "Real"}
    assert len(reals) < len(slave.vars)  # there are others
    assert slave._real_getters == {vr: var.getter for vr, var in reals.items()}
    settable = {vr: var.setter for vr, var in reals.items() if var.setter is not None}
    assert slave._real_setters == settable
    assert 0 < len(settable) < len(reals)  # outputs have no setter


def test_real_accessors_do_not_go_through_pythonfmu(slave_modules,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Known Real references are served from the tables alone."""
    from JointMotorRevolute import JointMotorRevolute

    slave = JointMotorRevolute(instance_name="tables", resources=None)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()  # fmi2Get is allowed from here on
    monkeypatch.setattr(Fmi2Slave, "get_real", lambda *args: pytest.fail("pythonfmu's"))
    monkeypatch.setattr(Fmi2Slave, "set_real", lambda *args: pytest.fail("pythonfmu's"))
    settable = sorted(slave._real_setters)
    values = [0.5 + k for k in range(len(settable))]
    slave.set_real(settable, values)
    assert slave.get_real(settable) == values
    assert all(type(value) is float for value in slave.get_real(sorted(slave._real_getters)))


def test_voltage_mode_holds_a_load_with_a_rate_and_records_the_clip() -> None:
    """Voltage mode: the load's rate alone (no curvature) enters the hold
    (ExactStepper.step_varying, the first-order hold), and a clipped voltage is an
    "enter" event with error 0 (voltage mode has no reference to miss)."""
    drive = JointDrive(ROTATION, mode=0, u_max=6.0, bandwidth=50.0, control_period=1e-3)
    oracle = copy.deepcopy(drive.stepper)
    drive.x = [0.1, 0.2, 0.3]
    reference = quintic_reference(0.0, 0.0)
    drive.advance(0.0, 0.01, 9.0, reference, 0.2, 0.5, 0.0)
    assert drive.x == oracle.step_varying([0.1, 0.2, 0.3], 6.0, ROTATION.Q + 0.2, 0.5, 0.0,
                                          0.01)
    assert drive.monitor.events == [("enter", 0.0, 0.0, 9.0)]
    x = list(drive.x)
    drive.advance(0.01, 0.01, 2.0, reference, 0.2, 0.0, 0.4)  # curvature alone
    assert drive.x == oracle.step_varying(x, 2.0, ROTATION.Q + 0.2, 0.0, 0.4, 0.01)
    assert drive.monitor.events[1:] == [("leave", 0.01, 0.0, 2.0)]


#: A drive none of whose parameters is 1 (ROTATION and STRETCH have K_M = R = 1, where
#: a product and a quotient by them are the same number).
ODD = MotorParameters(P=0.37, Q=0.03, K_M=0.8, K_a=0.45, R=1.7, L=0.06, k=0.4)


@pytest.mark.parametrize(("amplitude", "u_max"), [(0.3, 24.0), (2.0, 3.0)])
def test_drive_loop_is_the_plain_loop_for_a_drive_without_unit_parameters(
        amplitude: float, u_max: float) -> None:
    """The inlined law with every parameter and gain distinct from 1, bit for bit the
    plain loop (above), idle and governed; fragments and a load with
    rate and curvature."""
    fast, plain = drive_pair(ODD, u_max)
    t, governed = 0.0, False
    for h in [7e-4, 2.3e-3, 1e-2] * 40:
        load, rate, acc = 0.1 + 0.2 * math.sin(3 * t), 0.6 * math.cos(3 * t), -0.4
        fast.advance(t, h, 0.0, quintic_reference(t, amplitude), load, rate, acc)
        plain_advance(plain, t, h, quintic_reference(t, amplitude), load, rate, acc)
        assert drive_state(fast) == drive_state(plain), f"t = {t}"
        governed = governed or fast.governor.active
        t += h
    assert governed == (u_max < 24.0)
    gains = fast.gains
    assert 1.0 not in (gains.k_theta, gains.k_omega, gains.k_current, gains.k_integral)


def test_inlined_law_records_the_leave_of_a_saturation_it_finds() -> None:
    """A drive whose monitor is saturated while its governor is idle (a state that
    control() handles: it records the leave at the sample) does the same in the loop."""
    fast, plain = drive_pair(ROTATION, 24.0)
    for drive in (fast, plain):
        drive.monitor.update(0.0, True, 0.01, 30.0)
    fast.advance(0.0, 0.01, 0.0, quintic_reference(0.0, 0.5), 0.2)
    plain_advance(plain, 0.0, 0.01, quintic_reference(0.0, 0.5), 0.2, 0.0, 0.0)
    assert drive_state(fast) == drive_state(plain)
    assert [event[:2] for event in fast.monitor.events] == [("enter", 0.0), ("leave", 0.0)]


def test_drive_loop_does_not_ask_the_stepper_for_a_kept_whole_period() -> None:
    """Once the 1-ms hold is kept, a feasible 10-ms step (ten samples, governor idle)
    takes it from the cache in the loop: ExactStepper.matrices is not called at all."""
    drive, _ = drive_pair(ROTATION, 24.0)
    drive.advance(0.0, 0.01, 0.0, quintic_reference(0.0, 0.5), 0.2)
    calls: list[float] = []
    original = drive.stepper.matrices
    drive.stepper.matrices = lambda h: calls.append(h) or original(h)
    for k in range(1, 20):
        drive.advance(k * 0.01, 0.01, 0.0, quintic_reference(k * 0.01, 0.5), 0.2)
    assert not drive.governor.active and drive.samples_done >= 200
    assert calls == []
