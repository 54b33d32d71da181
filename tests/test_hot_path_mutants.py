"""Tests written for the survivors of the mutation run of the hot paths and of
``orchestrator.teardown`` (docs/testing.md, "Sample 4: the hot paths").

``orchestrator.teardown`` is otherwise exercised in child processes only
(``tests/test_teardown_stress.py``), which mutmut does not map to the mutated functions;
here it runs in-process.
"""

from __future__ import annotations

import copy
import ctypes
import math
import os
import sys
from pathlib import Path

import pytest
from pythonfmu import Fmi2Slave

from fmus.body_tilt.body_tilt_model import (
    ArmInputs,
    BodyParameters,
    BodyTiltModel,
    JointSample,
    joint_moment,
    moment_function,
)
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters
from orchestrator import teardown
from orchestrator.policies import reread_by_settle
from tests.cfmus import build_c_fmu, compiler
from tests.fakes import Feedthrough, build_system, connect
from tests.fmu_harness import open_slaves
from tests.test_hot_path import (
    BODY,
    ROTATION,
    STRETCH,
    drive_pair,
    drive_state,
    plain_advance,
    plain_integrate,
    quintic_reference,
)
from tests.test_teardown_stress import _pystate_offset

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
    RK4 of tests/test_hot_path.py with that jerk, bit for bit)."""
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


# == the runner's --functions (how this sample was chosen) ============================

def test_runner_function_keys_select_the_mutants_of_those_functions_only() -> None:
    from tools.mutation import function_key, of_functions

    names = ["fmus.m.x_joint_moment__mutmut_1", "fmus.m.x_joint_moment_rate__mutmut_1",
             "fmus.m.x\u01c1JointDrive\u01c1advance__mutmut_12",
             "fmus.m.x\u01c1JointDrive\u01c1advance_to__mutmut_1",
             "fmus.m.x\u01c1Other\u01c1advance__mutmut_2",
             "orchestrator.teardown.x_install__mutmut_1"]
    assert function_key("JointDrive.advance") == "x\u01c1JointDrive\u01c1advance__mutmut_"
    assert of_functions(names, ["joint_moment"]) == names[:1]
    assert of_functions(names, ["JointDrive.advance", "orchestrator.teardown."]) == [
        names[2], names[5]]
    assert of_functions(names, ["x\u01c1Other\u01c1"]) == [names[4]]  # a fragment as is


#: A drive none of whose parameters is 1 (ROTATION and STRETCH have K_M = R = 1, where
#: a product and a quotient by them are the same number).
ODD = MotorParameters(P=0.37, Q=0.03, K_M=0.8, K_a=0.45, R=1.7, L=0.06, k=0.4)


@pytest.mark.parametrize(("amplitude", "u_max"), [(0.3, 24.0), (2.0, 3.0)])
def test_drive_loop_is_the_plain_loop_for_a_drive_without_unit_parameters(
        amplitude: float, u_max: float) -> None:
    """The inlined law with every parameter and gain distinct from 1, bit for bit the
    plain loop (tests/test_hot_path.py), idle and governed; fragments and a load with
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
