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
import math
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
    substeps,
)
from fmus.body_tilt.BodyTilt import BodyTilt
from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters
from orchestrator import master as master_module
from orchestrator import run as run_module
from orchestrator.policies import reread_by_settle
from tests.fakes import Counter, Feedthrough, Integrator, build_system, connect
from tests.test_master import run as run_fakes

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
