"""BodyTilt: FMI 2.0 co-simulation slave of the arm2 robot body hanging on the line.

FMI plumbing only; the equations are in ``body_tilt_arm`` (the arm: parameters,
kinematics, loads) and ``body_tilt_model`` (the body and its inclinometer); see readme.md.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

from body_tilt_arm import (
    ALONG_LINE_JOINTS,
    DYNAMIC_LOADS,
    MIN_INTERNAL_STEP,
    POSE_LOADS,
    ArmInputs,
    BodyParameters,
    JointSample,
    end_effector,
    gravity_loads,
    normal_forces,
    rotation_inertia,
    rotation_inertia_rate,
)
from body_tilt_model import BodyTiltModel, Inclinometer
from conforming_slave import ConformingSlave, ParameterError
from pythonfmu import DefaultExperiment

JOINTS = ("rotation", "stretch", "lateral", "vertical")
JOINT_UNITS = {
    "rotation": ("rad", "rad/s", "rad/s2"),
    "stretch": ("m", "m/s", "m/s2"),
    "lateral": ("m", "m/s", "m/s2"),
    "vertical": ("m", "m/s", "m/s2"),
}
# Attributes of BodyTiltModel behind the state outputs phi, phi_dot, psi, psi_dot (the
# inclinometer readings tilt, tilt_cross go through the Inclinometer).
STATE_NAMES = ("phi", "phi_dot", "psi", "psi_dot")
# Attribute names of each joint's (q, qd, qdd) inputs, in JOINTS order.
MOTION_NAMES = tuple((f"{j}_q", f"{j}_qd", f"{j}_qdd") for j in JOINTS)
# Joints with a jerk input (the vertical joint, which moves only the hand, is extrapolated
# with constant acceleration).
JERK_JOINTS = ("rotation", "stretch", "lateral")
JERK_UNITS = {"rotation": "rad/s3", "stretch": "m/s3", "lateral": "m/s3"}
JOINT_SYMBOLS = {"rotation": "theta2", "stretch": "d3", "lateral": "d1", "vertical": "d4"}
# Table 1 at t = 0 (errata E1: millimetres, here in metres).
INITIAL_POSE = {"rotation": -math.pi / 2.0, "stretch": 0.3155, "lateral": 0.0085,
                "vertical": -0.1585}
# name -> (unit, min, max, description); defaults are those of BodyParameters.
PARAMETERS: dict[str, tuple[str | None, float | None, float | None, str]] = {
    "slope_deg": ("deg", -90.0, 90.0, "Line slope; inclinometer reading at rest"),
    "g": ("m/s2", 0.0, None, "Gravitational acceleration (paper: 9.8)"),
    "m_arm": ("kg", 0.0, None, "Mass of arm 2 (paper m2)"),
    "m_hand": ("kg", 0.0, None, "Mass of hand 2 at the end effector (paper m2*)"),
    "l_arm": ("m", 0.0, None, "Length of arm 2; its CoM is at d3 - l_arm/2 (paper)"),
    "k_rotation": (None, None, None, "Rotation shaft torque per joint torque (direct drive)"),
    "k_stretch": ("m/rad", None, None, "Stretch travel per motor angle (paper k, mm/rad)"),
    "k_lateral": ("m/rad", None, None, "Lateral travel per motor angle"),
    "k_vertical": ("m/rad", None, None, "Vertical travel per motor angle"),
    "h_base": ("m", None, None, "Depth of the arm base below the suspension point"),
    "z_base": ("m", None, None, "Lateral offset of the arm base from the line (along Z)"),
    "m_body": ("kg", 0.0, None, "Mass of the robot body without arm 2 and hand 2"),
    "l_body": ("m", 0.0, None, "Depth of the body's centre of mass below the line"),
    "r_gyration": ("m", 0.0, None, "Roll radius of gyration of the body about its centre "
                                   "of mass"),
    "k_clamp": ("N.m/rad", 0.0, None, "Roll stiffness of the clamps on the line beyond "
                                      "gravity (0: hanging freely)"),
    "I_body": ("kg.m2", 0.0, None, "Override of the body's roll inertia about the line; 0: "
                                   "m_body*(l_body^2 + r_gyration^2)"),
    "K_body": ("N.m/rad", 0.0, None, "Override of the body's roll stiffness; 0: "
                                     "m_body*g*l_body + k_clamp"),
    "c_body": ("N.m.s/rad", 0.0, None, "Body roll damping"),
    "T_sensor": ("s", 0.0, None, "Inclinometer time constant, both axes (first-order lag)"),
    "y_base": ("m", None, None, "Offset of the arm base from the suspension point along Y "
                                "(the hand joint's direction); the hand is at y_base + d4"),
    "r_gyration_pitch": ("m", 0.0, None, "Pitch radius of gyration of the body about its "
                                         "centre of mass"),
    "k_pitch_wheels": ("N.m/rad", 0.0, None, "Pitch stiffness of the wheel base on the line "
                                             "beyond gravity (about line tension x wheel "
                                             "spacing; 0: pivoting on one wheel)"),
    "I_pitch": ("kg.m2", 0.0, None, "Override of the body's pitch inertia about the "
                                    "suspension; 0: m_body*(l_body^2 + r_gyration_pitch^2)"),
    "K_pitch": ("N.m/rad", 0.0, None, "Override of the body's pitch stiffness; 0: "
                                      "m_body*g*l_body + k_pitch_wheels"),
    "c_pitch": ("N.m.s/rad", 0.0, None, "Body pitch damping"),
    "sensor_resolution": ("deg", 0.0, None, "Quantization step of both inclinometer "
                                            "readings (0: exact)"),
    "sensor_noise": ("deg", 0.0, None, "Standard deviation of the inclinometer's white noise, "
                                       "one sample per axis per communication step (0: none)"),
    "max_internal_step": ("s", 0.0, None, "Largest internal RK4 substep"),
}
# Integer parameters: name -> (min, max, description).
INTEGER_PARAMETERS: dict[str, tuple[int | None, int | None, str]] = {
    "along_line_joint": (1, 4, "Joint whose travel is along the line: 4 = the hand joint d4 "
                               "(Y along the line, the arm's plane across it), 1 = the "
                               "lateral joint d1 (Z and the arm's plane along the line)"),
    "sensor_seed": (None, None, "Seed of the inclinometer's noise (reproducible)"),
    "load_model": (0, 1, "Loads of the drives: 1 = the whole arm on the moving body "
                         "(gravity, centrifugal, Coriolis and reaction forces, the body's "
                         "motion) and the rotation's load inertia J_load; 0 = the gravity "
                         "loads of the pose on rotation and stretch alone (the paper's "
                         "model; J_load = 0)"),
}
# The only values an Integer parameter takes (the vendor annotation of allowed values).
ALLOWED_INTEGERS = {"along_line_joint": ALONG_LINE_JOINTS,
                    "load_model": (DYNAMIC_LOADS, POSE_LOADS)}
POSITIVE = ("m_arm", "m_hand", "l_arm", "T_sensor", "max_internal_step")
NON_NEGATIVE = ("m_body", "l_body", "r_gyration", "k_clamp", "I_body", "K_body", "c_body",
                "g", "r_gyration_pitch", "k_pitch_wheels", "I_pitch", "K_pitch", "c_pitch",
                "sensor_resolution", "sensor_noise")


class BodyTilt(ConformingSlave):
    """Arm-2 kinematics, gravity loads on the drives, body roll and pitch, dual-axis
    inclinometer."""

    description = ("Body of the arm2 live-line robot on the line: arm-2 kinematics, "
                   "the loads and the rotation's load inertia of the four drives, body roll "
                   "and pitch (2 DOF) and dual-axis inclinometer")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=15.0, step_size=1e-3)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        defaults = BodyParameters()
        for name in PARAMETERS:
            if name != "max_internal_step":
                setattr(self, name, getattr(defaults, name))
        for name in INTEGER_PARAMETERS:
            setattr(self, name, getattr(defaults, name))
        self.max_internal_step = 1e-3
        self.sensor: Inclinometer | None = None
        for joint in JOINTS:
            setattr(self, f"{joint}_q", INITIAL_POSE[joint])
            setattr(self, f"{joint}_qd", 0.0)
            setattr(self, f"{joint}_qdd", 0.0)
        for joint in JERK_JOINTS:
            setattr(self, f"{joint}_qddd", 0.0)
        self.model: BodyTiltModel | None = None
        # The direct outputs (end, loads, shaft torques) of the present pose, computed
        # once after the pose inputs change; None: not yet computed.
        self._pose_outputs: tuple[float, ...] | None = None
        # The drives' loads (at the shafts), their rates and accelerations, and the
        # rotation's load inertia and its rate for the present joint motion and body
        # state, kept the same way.
        self._load_outputs: tuple[float, ...] | None = None
        # After a step with jerk inputs: the joint motion continued to the step's end
        # (input attribute name -> value), which the direct outputs use until the host
        # sets a position (or a rotation or stretch velocity or acceleration) input
        # again; None: the outputs use the inputs.
        self._prediction: dict[str, float] | None = None

        for name, (unit, low, high, text) in PARAMETERS.items():
            self.declare(name, "parameter", unit=unit, min=low, max=high, description=text)
        for name, (low, high, text) in INTEGER_PARAMETERS.items():
            self.declare(name, "parameter", kind="Integer", min=low, max=high,
                         description=text,
                         allowed=ALLOWED_INTEGERS.get(name))

        for joint in JOINTS:
            units = JOINT_UNITS[joint]
            symbol = JOINT_SYMBOLS[joint]
            for suffix, unit, what in zip(("q", "qd", "qdd"), units,
                                          ("position", "velocity", "acceleration"), strict=True):
                setter = partial(self._set_pose if suffix == "q" else self._set_rate,
                                 f"{joint}_{suffix}")
                self.declare(f"{joint}.{suffix}", "input", unit=unit, setter=setter,
                             description=f"{joint.capitalize()} joint {symbol} {what}")
        for joint in JERK_JOINTS:
            self.declare(f"{joint}.qddd", "input", unit=JERK_UNITS[joint],
                         setter=partial(self._set_jerk, f"{joint}_qddd"),
                         description=f"{joint.capitalize()} joint {JOINT_SYMBOLS[joint]} "
                                     "jerk; the joint is extrapolated over the step with it "
                                     "(0: constant acceleration)")

        out = "output"
        state = ()
        pose = ("rotation.q", "stretch.q")
        self.declare("tilt", out, unit="deg", depends_on=state,
                     getter=partial(self._reading, 0),
                     description="Inclinometer, along-line axis: slope + body pitch psi, "
                                 "lagged, quantized, with noise")
        self.declare("tilt_cross", out, unit="deg", depends_on=state,
                     getter=partial(self._reading, 1),
                     description="Inclinometer, cross-line axis: body roll phi, lagged, "
                                 "quantized, with noise")
        self.declare("phi", out, unit="rad", depends_on=state,
                     getter=partial(self._state, 0),
                     description="Body roll about the line (positive: the body's +Z side "
                                 "rises, +Y if along_line_joint = 1)")
        self.declare("phi_dot", out, unit="rad/s", depends_on=state,
                     getter=partial(self._state, 1), description="Body roll rate")
        self.declare("psi", out, unit="rad", depends_on=state,
                     getter=partial(self._state, 2),
                     description="Body pitch about the horizontal axis across the line "
                                 "(positive: the body's +Y end rises, +Z if "
                                 "along_line_joint = 1)")
        self.declare("psi_dot", out, unit="rad/s", depends_on=state,
                     getter=partial(self._state, 3), description="Body pitch rate")
        self.declare("end.x", out, unit="m", depends_on=pose,
                     getter=partial(self._pose, 0),
                     description="End effector X (vertical) = d3 sin(theta2)")
        self.declare("end.y", out, unit="m", depends_on=("vertical.q",),
                     getter=partial(self._pose, 1),
                     description="End effector Y (longitudinal) = d4")
        self.declare("end.z", out, unit="m",
                     depends_on=("rotation.q", "stretch.q", "lateral.q"),
                     getter=partial(self._pose, 2),
                     description="End effector Z (lateral) = d1 + d3 cos(theta2)")
        self.declare("load.rotation", out, unit="N.m", depends_on=pose,
                     getter=partial(self._pose, 3),
                     description="Gravity torque on the rotation joint (opposes +rotation)")
        # (m_arm + m_hand) g sin(theta2): the stretch load does not depend on d3.
        self.declare("load.stretch", out, unit="N", depends_on=("rotation.q",),
                     getter=partial(self._pose, 4),
                     description="Gravity force on the stretch joint (opposes extension)")
        across = {"rotation": "the rotation bearing (the weight of arm and hand)",
                  "stretch": "the stretch guide ((m_arm + m_hand) g |cos(theta2)|)",
                  "lateral": "the lateral guide (the weight of arm and hand)",
                  "vertical": "the vertical joint's guide (the hand's weight)"}
        for index, (joint, what) in enumerate(across.items(), start=5):
            self.declare(f"normal_force.{joint}", out, unit="N",
                         depends_on=("rotation.q",) if joint == "stretch" else (),
                         getter=partial(self._pose, index),
                         description=f"Normal force on {what}, for its Coulomb friction")
        # The drives' loads read the joints' motion (positions, velocities,
        # accelerations, jerks) and the body's state; no algebraic loop: a drive's qdd
        # and qddd depend on the load its last step ended with, not on its inputs. The
        # lateral load (along Z) does not see the hand's travel d4 (along Y), nor the
        # vertical load (along Y) the lateral joint: the body turns about Y and Z only.
        # The rates see the jerks (through the speeds the motion extrapolates); the
        # lateral joint's own speed enters no load of its own (a slide across the arm).
        for index, joint in enumerate(JOINTS):
            unseen = {"lateral": "vertical", "vertical": "lateral"}.get(joint)
            motion = tuple(f"{j}.{suffix}" for j in JOINTS if j != unseen
                           for suffix in ("q", "qd", "qdd"))
            jerked = motion + tuple(f"{j}.qddd" for j in JERK_JOINTS
                                    if j != unseen and not j == joint == "lateral")
            self.declare(f"tau_load.{joint}", out, unit="N.m", depends_on=motion,
                         getter=partial(self._loads, index),
                         description=f"Load torque at the {joint} motor shaft: gravity, the "
                                     "arm's centrifugal, Coriolis and reaction forces and the "
                                     "body's motion, beyond the inertia the drive models")
            self.declare(f"tau_load_rate.{joint}", out, unit="N.m/s", depends_on=jerked,
                         getter=partial(self._loads, 4 + index),
                         description=f"Time derivative of tau_load.{joint} along the "
                                     "extrapolated motion")
            self.declare(f"tau_load_acc.{joint}", out, unit="N.m/s2", depends_on=jerked,
                         getter=partial(self._loads, 8 + index),
                         description=f"Second time derivative of tau_load.{joint} along the "
                                     "extrapolated motion")
        self.declare("J_load.rotation", out, unit="kg.m2", depends_on=("stretch.q",),
                     getter=partial(self._loads, 12),
                     description="Load inertia of the rotation joint about its axis: "
                                 "m_arm ((d3 - l_arm/2)^2 + l_arm^2/12) + m_hand d3^2")
        self.declare("J_load_rate.rotation", out, unit="kg.m2/s",
                     depends_on=("stretch.q", "stretch.qd"), getter=partial(self._loads, 13),
                     description="Time derivative of J_load.rotation")

    # -- values ------------------------------------------------------------------
    def _params(self) -> BodyParameters:
        if self.model is not None:
            return self.model.params
        return BodyParameters(**{name: getattr(self, name) for name in PARAMETERS
                                 if name != "max_internal_step"},
                              **{name: int(getattr(self, name))
                                 for name in INTEGER_PARAMETERS})

    def _inputs(self) -> ArmInputs:
        return ArmInputs(*(JointSample(getattr(self, f"{j}_q"), getattr(self, f"{j}_qd"),
                                       getattr(self, f"{j}_qdd")) for j in JOINTS))

    def _state(self, index: int) -> float:
        if self.model is None:
            return 0.0
        return getattr(self.model, STATE_NAMES[index])

    def _reading(self, index: int) -> float:
        """Inclinometer reading ``index`` (0: along the line, 1: across it) [deg]."""
        if self.model is None or self.sensor is None:
            return (float(self.slope_deg), 0.0)[index]
        return self.sensor.read(self.model.tilt, self.model.tilt_cross)[index]

    def _set_pose(self, attr: str, value: float) -> None:
        setattr(self, attr, value)
        self._pose_outputs = None
        self._load_outputs = None
        if self._prediction is not None:
            self._end_prediction()

    def _set_rate(self, attr: str, value: float) -> None:
        setattr(self, attr, value)
        self._load_outputs = None
        if self._prediction is not None:
            self._end_prediction()

    def _set_jerk(self, attr: str, value: float) -> None:
        setattr(self, attr, value)
        self._load_outputs = None

    def _end_prediction(self) -> None:
        """The host sets joint inputs again: the direct outputs follow the inputs."""
        self._prediction = None
        self._pose_outputs = None
        self._load_outputs = None

    def _motion(self) -> dict[str, Any]:
        """Where the direct outputs read the joint motion: the prediction, or the inputs
        (the instance's attributes)."""
        return vars(self) if self._prediction is None else self._prediction

    def _loads(self, index: int) -> float:
        """Output ``index`` of (tau_load.<joint> [N·m], tau_load_rate.<joint> [N·m/s],
        tau_load_acc.<joint> [N·m/s²], each for the four joints, J_load.rotation
        [kg·m²], J_load_rate.rotation [kg·m²/s]), computed once per joint motion and
        body state (before initialization ends: every read)."""
        values = self._load_outputs
        if values is None:
            params = self._params()
            m = self._motion()
            (th, th_d, th_dd), (st, st_d, st_dd), (la, la_d, la_dd), (ve, ve_d, ve_dd) = \
                MOTION_NAMES
            arm = ArmInputs(JointSample(m[th], m[th_d], m[th_dd]),
                            JointSample(m[st], m[st_d], m[st_dd]),
                            JointSample(m[la], m[la_d], m[la_dd]),
                            JointSample(m[ve], m[ve_d], m[ve_dd]))
            jerks = (self.rotation_qddd, self.stretch_qddd, self.lateral_qddd, 0.0)
            model = self.model
            if model is None:  # not initialized: the body at rest, trimmed for ``arm``
                model = BodyTiltModel.trimmed(params, arm, 1.0)
            loads, rates, accelerations = model.drive_loads(arm, jerks)
            d3, d3_d = m["stretch_q"], m["stretch_qd"]
            inertia = (rotation_inertia(params, d3), rotation_inertia_rate(params, d3, d3_d))
            if int(params.load_model) == POSE_LOADS:
                inertia = (0.0, 0.0)  # the drive's P holds the arm
            values = (*loads, *rates, *accelerations, *inertia)
            if self.model is not None:
                self._load_outputs = values
        return values[index]

    def _pose(self, index: int) -> float:
        """Direct output ``index`` of (end.x, end.y, end.z, load.rotation, load.stretch,
        normal_force.rotation, .stretch, .lateral, .vertical), all computed once per
        pose.

        Before initialization ends the parameters may still change: nothing is kept.
        """
        values = self._pose_outputs
        if values is None:
            params = self._params()
            source = self._motion()
            theta2, d3 = source["rotation_q"], source["stretch_q"]
            values = (*end_effector(theta2, d3, source["lateral_q"], source["vertical_q"]),
                      *gravity_loads(params, theta2, d3), *normal_forces(params, theta2))
            if self.model is not None:
                self._pose_outputs = values
        return values[index]

    # -- life cycle -----------------------------------------------------------------
    def check_parameters(self) -> None:
        for name in PARAMETERS:
            self.require_finite(name, getattr(self, name))
        for name in POSITIVE:
            self.require_positive(name, getattr(self, name))
        for name in NON_NEGATIVE:
            self.require_non_negative(name, getattr(self, name))
        if abs(float(self.slope_deg)) >= 90.0:
            raise ParameterError(f"slope_deg = {self.slope_deg!r} must satisfy "
                                 "|slope_deg| < 90")
        for name in INTEGER_PARAMETERS:
            value = getattr(self, name)
            if int(value) != value:
                raise ParameterError(f"{name} = {value!r} must be an integer")
        params = self._params()
        why = params.impossibility()
        if why is not None:
            raise ParameterError(why)
        step = params.max_stable_step()
        if step < MIN_INTERNAL_STEP:
            raise ParameterError(
                f"I_body/K_body/c_body/I_pitch/K_pitch/c_pitch/T_sensor: the body's roll "
                f"(inertia {params.inertia:.6g} kg.m2, stiffness {params.stiffness:.6g} "
                f"N.m/rad, damping {params.c_body:.6g} N.m.s/rad), its pitch (inertia "
                f"{params.pitch_inertia:.6g} kg.m2, stiffness {params.pitch_stiffness:.6g} "
                f"N.m/rad, damping {params.c_pitch:.6g} N.m.s/rad) or its sensor lag "
                f"({params.T_sensor:.6g} s) needs internal steps of {step:.3g} s, shorter "
                f"than the {MIN_INTERNAL_STEP:g} s that bound an FMU step's work")

    def initialize(self) -> None:
        params = BodyParameters(**{name: float(getattr(self, name)) for name in PARAMETERS
                                   if name != "max_internal_step"},
                                **{name: int(getattr(self, name))
                                   for name in INTEGER_PARAMETERS})
        for joint in JOINTS:
            for suffix in ("q", "qd", "qdd"):
                value = getattr(self, f"{joint}_{suffix}")
                if not math.isfinite(value):
                    raise ParameterError(f"{joint}.{suffix} = {value!r} must be finite at "
                                         "initialization (the inputs set the trim)")
        arm = self._inputs()
        self.model = BodyTiltModel.trimmed(params, arm, float(self.max_internal_step))
        # The inclinometer's first sample (its noise) is that of the initial state.
        self.sensor = Inclinometer(params)
        self.sensor.sample()
        self._pose_outputs = None
        self._load_outputs = None
        self._prediction = None

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.model is None or self.failed:
            return False
        rotation = (self.rotation_q, self.rotation_qd, self.rotation_qdd)
        stretch = (self.stretch_q, self.stretch_qd, self.stretch_qdd)
        lateral = (self.lateral_q, self.lateral_qd, self.lateral_qdd)
        jerks = (self.rotation_qddd, self.stretch_qddd, self.lateral_qddd)
        if not all(map(math.isfinite, (*rotation, *stretch, *lateral, *jerks, self.vertical_q,
                                       self.vertical_qd, self.vertical_qdd))):
            self.log(f"joint inputs are not finite at t = {current_time!r} s: "
                     f"{self._inputs()}, jerks (rotation, stretch, lateral) {jerks}")
            return False
        before = self.model.state
        self.model.integrate(step_size, rotation, stretch, lateral, jerks,
                             (self.vertical_q, self.vertical_qd, self.vertical_qdd))
        if not all(math.isfinite(v) for v in self.model.state):
            # Keep the last finite state so that no output ever reads NaN.
            self.model.state = before
            self.log(f"body state diverged in the step from t = {current_time!r} s")
            return False
        if self.sensor is not None:
            self.sensor.sample()
        self._load_outputs = None  # the body moved
        if jerks[0] or jerks[1] or jerks[2]:
            self._predict(step_size, jerks)
        return True

    def _predict(self, h: float, jerks: tuple[float, float, float]) -> None:
        """Continue the joint motion to the end of the step, as the step did (constant
        jerk; the vertical joint, which has no jerk input, with constant acceleration),
        for the direct outputs read before the host sets the inputs of the new time (a
        host that reads every output right after ``doStep``)."""
        inputs = vars(self)
        prediction = {}
        for (name_q, name_qd, name_qdd), jerk in zip(MOTION_NAMES, (*jerks, 0.0)):
            q, qd, qdd = inputs[name_q], inputs[name_qd], inputs[name_qdd]
            prediction[name_q] = q + h * (qd + h * (0.5 * qdd + h * jerk / 6.0))
            prediction[name_qd] = qd + h * (qdd + 0.5 * h * jerk)
            prediction[name_qdd] = qdd + h * jerk
        self._prediction = prediction
        self._pose_outputs = None
        self._load_outputs = None
