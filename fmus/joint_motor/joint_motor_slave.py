"""Shared FMI 2.0 slave of one arm2 joint motor and its drive.

FMI plumbing only; the equations are in ``joint_motor_model``. Two FMUs are built
from this one class: ``JointMotorRevolute`` (joint unit rad) and
``JointMotorPrismatic`` (joint unit m). Each is a two-line script that only sets
:attr:`JointMotorSlave.joint_kind`; the joint kind decides the units declared for
the joint-side variables (q, q_ref, q0, force, ...), nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

from conforming_slave import ConformingSlave, ParameterError
from joint_motor_control import REGENERATION, STRATEGIES, Reference
from joint_motor_friction import FrictionParameters
from joint_motor_limits import SaturationReport
from joint_motor_model import JointDrive
from joint_motor_plant import MotorParameters
from pythonfmu import DefaultExperiment

# Joint-side units per joint kind: position, velocity, acceleration, jerk,
# transmission k (joint unit per motor rad), joint-side force.
JOINT_UNITS: dict[str, dict[str, str | None]] = {
    "revolute": {"q": "rad", "qd": "rad/s", "qdd": "rad/s2", "qddd": "rad/s3",
                 "qdddd": "rad/s4", "qddddd": "rad/s5", "k": None, "force": "N.m",
                 "inertia": "kg.m2", "inertia_rate": "kg.m2/s"},
    "prismatic": {"q": "m", "qd": "m/s", "qdd": "m/s2", "qddd": "m/s3",
                  "qdddd": "m/s4", "qddddd": "m/s5", "k": "m/rad", "force": "N",
                  "inertia": "kg", "inertia_rate": "kg/s"},
}
# An explicit q0 further than this from q_ref [joint unit] is a start-pose mismatch.
START_POSE_TOLERANCE = 1e-9
# Following-error window per joint kind [rad, m]: the normal tracking bound of the drive
# (the shipped servo tracks feasible plans within 2.2e-6 rad and 1.2e-7 m).
DEFAULT_WINDOW: dict[str, float] = {"revolute": 1e-3, "prismatic": 1e-4}
# Peak current limit per joint kind [A] (docs/parameters.md): the screw joints' is the
# paper's motor capacity, 1 163.244 N.mm, over K_M = 0.5 N.m/A; the rotation's is a 20-A
# drive, since the paper's 13 815.36 N.mm is no more than the arm's static moment at full
# extension (13.6 N.m) and would leave nothing to brake it with.
DEFAULT_CURRENT_LIMIT: dict[str, float] = {"revolute": 20.0, "prismatic": 1.163244 / 0.5}
# The winding's thermal resistance to ambient [K/W] and time constant [s] per joint kind
# (docs/parameters.md): a 100-W-class motor for the direct drive, a 20-W class for the
# screws; a class-F-insulated winding limited to 125 degC, 25 degC ambient.
DEFAULT_THERMAL: dict[str, tuple[float, float]] = {"revolute": (1.5, 60.0),
                                                   "prismatic": (10.0, 20.0)}
T_AMBIENT, T_WINDING_MAX = 298.15, 398.15
# The shortest control period a drive may have [s]: a 10-ms step then takes 10 000
# samples; a shorter one (1e-12 s) would make every step take for ever, so it is refused.
MIN_CONTROL_PERIOD = 1e-6
# K_M above K_a by more than this fraction is a motor that makes energy.
PASSIVITY_TOLERANCE = 1e-9
#: The motor parameters the controller has a model of: name -> (unit, description).
CONTROLLER_MODEL: dict[str, tuple[str, str]] = {
    "P": ("kg.m2", "inertia"), "K_M": ("N.m/A", "torque constant"),
    "K_a": ("V.s/rad", "back-EMF constant"), "R": ("Ohm", "resistance"),
    "L": ("H", "inductance"),
}


#: The inputs a step uses, in the order do_step checks them (a non-finite one fails it).
STEP_INPUTS = ("U", "q_ref", "qd_ref", "qdd_ref", "qddd_ref", "qdddd_ref", "qddddd_ref",
               "tau_load", "tau_load_rate", "tau_load_acc", "normal_force", "J_load",
               "J_load_rate")
# Friction parameters per joint kind beyond the common ones: the lever of mu*N at a
# revolute joint (a bearing's friction radius [m]) and the lead screw's forward
# efficiency of a prismatic one.
KIND_FRICTION = {"revolute": "friction_radius", "prismatic": "screw_efficiency"}


class JointMotorSlave(ConformingSlave):
    """DC joint motor of eq. (10)-(12) with a voltage input or a digital servo drive."""

    joint_kind: ClassVar[str] = "revolute"
    # Defaults: the arm2 rotation joint (direct drive) or stretch joint (screw). The
    # rotation's P is the paper's arm lumped at full length, for a drive used alone; in
    # arm2 its P is the motor's own 5e-4 kg.m2 and the body gives the arm's as J_load.
    DEFAULT_INERTIA: ClassVar[dict[str, float]] = {"revolute": 1.105, "prismatic": 0.00053125}
    DEFAULT_TRANSMISSION: ClassVar[dict[str, float]] = {"revolute": 1.0, "prismatic": 0.0025}
    # The passive motor of the physical set (errata E6): K_M = K_a, the paper's torque
    # constant kept for the direct drive, its back-EMF constant for the screw joints.
    DEFAULT_MOTOR_CONSTANT: ClassVar[dict[str, float]] = {"revolute": 1.0, "prismatic": 0.5}
    description = ("Joint DC motor of the arm2 live-line robot, eq. (10)-(19), "
                   "with a digital servo drive")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=15.0, step_size=1e-3)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        units = JOINT_UNITS[self.joint_kind]
        joint = units["q"]
        # Defaults: the physical arm2 joint of this kind (docs/parameters.md).
        self.P = self.DEFAULT_INERTIA[self.joint_kind]
        self.Q = 0.0
        self.K_M = self.DEFAULT_MOTOR_CONSTANT[self.joint_kind]
        self.K_a = self.DEFAULT_MOTOR_CONSTANT[self.joint_kind]
        self.R = 1.0
        self.L = 0.1
        self.k = self.DEFAULT_TRANSMISSION[self.joint_kind]
        self.U_max = 24.0
        self.mode = 1
        self.q0 = 0.0
        self.q0_given = False
        self.start_at_reference = True
        self.bandwidth = 50.0
        self.control_period = 1e-3
        self.U = 0.0
        self.q_ref = 0.0
        self.qd_ref = 0.0
        self.qdd_ref = 0.0
        self.qddd_ref = 0.0
        self.qdddd_ref = 0.0
        self.qddddd_ref = 0.0
        self.tau_load = 0.0
        self.tau_load_rate = 0.0
        self.tau_load_acc = 0.0
        # After a step: the load and its rate as the step continued them to its end, the
        # load the motor had there, which qdd and qddd use (so that neither depends on
        # the present load inputs: a body whose load reads qdd closes no algebraic loop
        # through them); None before initialization ends: they use the inputs.
        self._load_end: float | None = None
        self._rate_end: float | None = None
        # The joint's load inertia (joint units: kg.m2 or kg) and its rate, inputs; after
        # a step, the inertia continued to its end, as _load_end.
        self.J_load = 0.0
        self.J_load_rate = 0.0
        self._inertia_end: float | None = None
        self.saturation_strategy = REGENERATION
        self.following_error_window = DEFAULT_WINDOW[self.joint_kind]
        self.I_max = DEFAULT_CURRENT_LIMIT[self.joint_kind]
        self.R_th, self.tau_th = DEFAULT_THERMAL[self.joint_kind]
        self.T_ambient = T_AMBIENT
        self.T_max = T_WINDING_MAX
        self.alpha_R = 0.0
        # The controller's own model of the motor (0: the plant's value) and the sensors
        # (0: perfect).
        for name in CONTROLLER_MODEL:
            setattr(self, f"controller_{name}", 0.0)
        self.encoder_resolution = 0.0
        self.current_noise = 0.0
        self.noise_seed = 0
        # Friction (docs/parameters.md; all 0: a frictionless joint, the default) and
        # the counterbalance (0: none).
        self.friction_viscous = 0.0
        self.friction_coulomb = 0.0
        self.friction_mu = 0.0
        self.friction_radius = 0.0
        self.screw_efficiency = 1.0
        self.stiction_ratio = 1.0
        self.counterbalance = 0.0
        self.normal_force = 0.0
        self.drive: JointDrive | None = None
        self.reports = self._reports(joint, voltage_mode=False)
        self.t_start = 0.0

        par = "parameter"
        self.declare("P", par, unit="kg.m2", min=0.0,
                     description="Inertia at the motor shaft (paper's P)")
        self.declare("Q", par, unit="N.m", description="Constant load torque at the shaft")
        self.declare("K_M", par, unit="N.m/A", min=0.0, description="Torque constant")
        self.declare("K_a", par, unit="V.s/rad", min=0.0, description="Back-EMF constant")
        self.declare("R", par, unit="Ohm", min=0.0, description="Armature resistance")
        self.declare("L", par, unit="H", min=0.0, description="Armature inductance")
        self.declare("k", par, unit=units["k"],
                     description=f"Transmission q = k*theta ({joint} per motor rad)")
        self.declare("U_max", par, unit="V", min=0.0, description="Drive voltage limit")
        self.declare("mode", par, kind="Integer", min=0, max=1,
                     description="0 = voltage input U (open loop), 1 = servo on q_ref")
        self.declare("q0", par, unit=joint, setter=self._set_q0,
                     description="Initial joint position; used in voltage mode or with "
                                 "start_at_reference = false")
        self.declare("start_at_reference", par, kind="Boolean",
                     description="Servo mode: start at q_ref as given at initialization "
                                 "(true) or at q0 (false)")
        self.declare("bandwidth", par, unit="1/s", min=0.0,
                     description="Servo closed-loop poles at -bandwidth")
        self.declare("control_period", par, unit="s", min=0.0,
                     description="Drive sample period (zero-order hold)")
        self.declare("I_max", par, unit="A", min=0.0,
                     description="Peak current limit of the drive: the servo's current "
                                 "command is limited to +-I_max (servo mode)")
        self.declare("R_th", par, unit="K/W", min=0.0,
                     description="Thermal resistance of the winding to ambient")
        self.declare("tau_th", par, unit="s", min=0.0,
                     description="Thermal time constant of the winding (0: no thermal "
                                 "model)")
        self.declare("T_ambient", par, unit="K", min=0.0,
                     description="Ambient temperature; the winding starts at it and R is "
                                 "its resistance at it")
        self.declare("T_max", par, unit="K", min=0.0,
                     description="Largest permissible winding temperature (warns beyond)")
        self.declare("alpha_R", par, unit="1/K", min=0.0,
                     description="Temperature coefficient of the winding resistance "
                                 "(copper 0.00393; 0: R constant)")
        self.declare("saturation_strategy", par, kind="Integer", min=0, max=2,
                     description="Servo beyond U_max: 0 = clamping with conditional "
                                 "integration, 1 = clamping with back-calculation, "
                                 "2 = regeneration (clamping within the following-error "
                                 "window, a reference governor beyond it)")
        self.declare("following_error_window", par, unit=joint, min=0.0,
                     description="Following-error window: a larger |q_ref - q| warns and, "
                                 "with saturation_strategy = 2, starts the regeneration")
        for name, (unit, what) in CONTROLLER_MODEL.items():
            self.declare(f"controller_{name}", par, unit=unit, min=0.0,
                         description=f"The {what} the servo's design and feedforward "
                                     f"assume; 0: the plant's {name}")
        self.declare("encoder_resolution", par, unit="rad", min=0.0,
                     description="Quantum of the motor angle the servo reads (2*pi / "
                                 "counts per turn); 0: exact")
        self.declare("current_noise", par, unit="A", min=0.0,
                     description="Standard deviation of the current sensor's white noise "
                                 "at each sample; 0: exact")
        self.declare("noise_seed", par, kind="Integer",
                     description="Seed of the current sensor's noise (reproducible)")
        force = units["force"]
        self.declare("friction_viscous", par, unit=f"{force}.s/{joint}", min=0.0,
                     description="Viscous friction at the joint (force per joint velocity)")
        self.declare("friction_coulomb", par, unit=force, min=0.0,
                     description="Constant Coulomb friction at the joint")
        self.declare("friction_mu", par, min=0.0,
                     description="Coulomb friction coefficient of the input normal_force")
        if self.joint_kind == "revolute":
            self.declare("friction_radius", par, unit="m", min=0.0,
                         description="Friction radius of the bearing: the Coulomb torque "
                                     "of the normal force is friction_mu*normal_force*"
                                     "friction_radius")
        else:
            self.declare("screw_efficiency", par, min=0.0, max=1.0,
                         description="Forward efficiency of the lead screw (1: lossless); "
                                     "back-drive efficiency 2 - 1/screw_efficiency, "
                                     "self-locking at <= 0.5")
        self.declare("stiction_ratio", par, min=1.0,
                     description="Static over kinetic Coulomb friction (>= 1)")
        self.declare("counterbalance", par, min=0.0, max=1.0,
                     description="Fraction of the load (Q + tau_load) carried by a balancer "
                                 "on the joint (0: none)")

        self.declare("U", "input", unit="V", description="Armature voltage (mode 0)")
        self.declare("q_ref", "input", unit=joint, description="Reference position")
        self.declare("qd_ref", "input", unit=units["qd"], description="Reference velocity")
        self.declare("qdd_ref", "input", unit=units["qdd"],
                     description="Reference acceleration")
        self.declare("qddd_ref", "input", unit=units["qddd"], description="Reference jerk")
        self.declare("qdddd_ref", "input", unit=units["qdddd"],
                     description="Reference snap (4th derivative); 0: the jerk is held "
                                 "over a step")
        self.declare("qddddd_ref", "input", unit=units["qddddd"],
                     description="Reference crackle (5th derivative); with the snap the "
                                 "reference is extrapolated exactly for a quintic")
        self.declare("tau_load", "input", unit="N.m", setter=self._set_tau_load,
                     description="External load torque at the motor shaft (opposes motion)")
        self.declare("tau_load_rate", "input", unit="N.m/s", setter=self._set_tau_load_rate,
                     description="Time derivative of tau_load at the communication point; "
                                 "the load is extrapolated over the step with it (0: held)")
        self.declare("tau_load_acc", "input", unit="N.m/s2",
                     description="Second time derivative of tau_load at the communication "
                                 "point (0: the load is extrapolated linearly)")
        self.declare("J_load", "input", unit=units["inertia"], setter=self._set_inertia,
                     description="Load inertia of the joint beyond P, in joint units (the "
                                 "shaft sees k^2 times it): the pose-dependent inertia of "
                                 "what the joint moves; 0: P alone (P + k^2 J_load > 0)")
        self.declare("J_load_rate", "input", unit=units["inertia_rate"],
                     description="Time derivative of J_load; a step carries the inertia of "
                                 "its midpoint, J_load + J_load_rate*h/2")
        self.declare("normal_force", "input", unit="N",
                     description="Normal force the joint's guide or bearing carries (its "
                                 "Coulomb friction is friction_mu times it); held over a "
                                 "step")

        out = "output"
        state = ()
        # The drive's accounts (times at a limit, running peaks, energy integrals) are kept
        # at its sample instants and read at communication points: discrete, so that no
        # master interpolates them or weighs them as coupling signals in an error estimate.
        account = "discrete"
        self.declare("theta", out, unit="rad", depends_on=state,
                     getter=self._theta, description="Motor angle")
        self.declare("omega", out, unit="rad/s", depends_on=state,
                     getter=self._omega, description="Motor speed")
        self.declare("i", out, unit="A", depends_on=state, limits={"min": "-I_max",
                                                                   "max": "I_max"},
                     getter=self._current, description="Armature current")
        self.declare("q", out, unit=joint, depends_on=state, getter=self._q,
                     description="Joint position")
        self.declare("qd", out, unit=units["qd"], depends_on=state, getter=self._qd,
                     description="Joint velocity")
        self.declare("qdd", out, unit=units["qdd"], depends_on=("J_load",),
                     getter=self._qdd, description="Joint acceleration")
        self.declare("qddd", out, unit=units["qddd"],
                     # The load as the last step left it, not the present inputs.
                     depends_on=("J_load", "J_load_rate", "qddd_ref"),
                     getter=self._qddd,
                     description="Joint jerk d(qdd)/dt from the motor equations and "
                                 "tau_load_rate (servo: the current's mean slope since the "
                                 "last sample; voltage mode: with the last step's voltage)")
        self.declare("tau", out, unit="N.m", depends_on=state, getter=self._tau,
                     description="Motor torque K_M*i")
        self.declare("force", out, unit=units["force"], depends_on=state,
                     getter=self._force, description="Joint-side drive load K_M*i/k")
        self.declare("U_applied", out, unit="V", depends_on=state,
                     limits={"min": "-U_max", "max": "U_max"}, getter=self._u_applied,
                     description="Armature voltage applied over the last hold")
        self.declare("saturated", out, kind="Boolean", depends_on=state,
                     getter=self._saturated,
                     description="The applied voltage is clipped at +-U_max over the "
                                 "present hold (voltage mode: |U| > U_max)")
        self.declare("saturation_time", out, variability=account, unit="s", depends_on=state,
                     getter=self._of_drive(JointDrive.saturation_time), summary="final",
                     summary_label="saturation time",
                     description="Cumulative time the applied voltage was at +-U_max")
        self.declare("regeneration_time", out, variability=account, unit="s", depends_on=state,
                     getter=self._of_drive(JointDrive.regeneration_time), summary="final",
                     summary_label="regeneration time",
                     description="Cumulative time the reference governor was in charge "
                                 "(saturation_strategy = 2)")
        self.declare("following_error_time", out, variability=account, unit="s", depends_on=state,
                     getter=self._of_drive(JointDrive.following_error_time),
                     description="Cumulative time |q_ref - q| was beyond "
                                 "following_error_window at the drive's samples")
        self.declare("current_limit_time", out, variability=account, unit="s",
                     depends_on=state, getter=self._of_drive(JointDrive.current_limit_time),
                     summary="final",
                     summary_label="current-limit time",
                     description="Cumulative time the servo's current command was at "
                                 "+-I_max")
        self.declare("overcurrent_time", out, variability=account, unit="s",
                     depends_on=state, getter=self._of_drive(JointDrive.overcurrent_time),
                     description="Cumulative time |i| was beyond I_max at the samples "
                                 "(only while the voltage cannot hold it)")
        self.declare("T_winding", out, unit="K", depends_on=state, limits={"max": "T_max"},
                     getter=self._temperature, summary="final",
                     summary_label="winding temperature",
                     description="Winding temperature (first-order thermal model)")
        self.declare("I_continuous", out, variability=account, unit="A", depends_on=state,
                     getter=self._of_drive(JointDrive.continuous_current),
                     description="Continuous current the winding carries at T_max, "
                                 "sqrt((T_max - T_ambient)/(R_th*R(T_max)))")
        self.declare("peak_U", out, variability=account, unit="V", depends_on=state,
                     limits={"max": "U_max"}, getter=self._of_drive(lambda d: d.peak_voltage),
                     summary="final", summary_label="peak |U|",
                     description="Largest |applied voltage| so far, over every hold")
        self.declare("peak_i", out, variability=account, unit="A", depends_on=state,
                     limits={"max": "I_max"}, getter=self._of_drive(lambda d: d.peak_current),
                     summary="final", summary_label="peak |i|",
                     description="Largest |armature current| so far, at every sample "
                                 "instant and step end")
        energy = "Energy account of the run so far (exact integrals over every hold): "
        self.declare("E_electrical", out, variability=account, unit="J", depends_on=state,
                     getter=self._of_drive(lambda d: d.energy_in), summary="final",
                     summary_label="electrical energy",
                     description=energy + "electrical energy drawn from the supply, "
                                          "integral of U*i dt (negative: returned)")
        self.declare("E_copper", out, variability=account, unit="J", depends_on=state,
                     getter=self._of_drive(lambda d: d.energy_copper),
                     description=energy + "copper loss, integral of R*i^2 dt")
        self.declare("E_conversion", out, variability=account, unit="J", depends_on=state,
                     getter=self._of_drive(JointDrive.conversion_loss),
                     description=energy + "conversion loss, integral of (K_a - K_M)*i*omega "
                                          "dt (0 for K_M = K_a; negative: a motor that "
                                          "makes energy, K_M > K_a)")
        self.declare("E_mechanical", out, variability=account, unit="J", depends_on=state,
                     getter=self._of_drive(lambda d: d.energy_load), summary="final",
                     summary_label="mechanical work",
                     description=energy + "mechanical work done on the load, integral of "
                                          "(Q + tau_load)*omega dt")
        self.declare("E_stored", out, unit="J", depends_on=state,
                     getter=self._of_drive(JointDrive.stored_energy),
                     description="Energy stored now: L*i^2/2 + P*omega^2/2")
        self.declare("energy_balance", out, variability=account, unit="J", depends_on=state,
                     getter=self._of_drive(JointDrive.energy_residual),
                     description="E_electrical - E_copper - E_conversion - E_mechanical - "
                                 "E_friction - (E_stored - its start value): 0 but for "
                                 "rounding")
        self.declare("E_friction", out, variability=account, unit="J", depends_on=state,
                     getter=self._of_drive(lambda d: d.energy_friction), summary="final",
                     summary_label="friction loss",
                     description=energy + "friction loss (Coulomb, lead screw, viscous)")
        self.declare("friction_force", out, unit=force, depends_on=state,
                     getter=self._friction_force,
                     description="Friction at the joint opposing the motion: the Coulomb "
                                 "friction of the present control period plus the viscous "
                                 "(0 while the joint is stuck)")
        self.declare("stuck", out, kind="Boolean", depends_on=state, getter=self._stuck,
                     description="The joint is held at rest by static friction")
        self.declare("peak_power", out, variability=account, unit="W", depends_on=state,
                     getter=self._of_drive(lambda d: d.peak_power),
                     description="Largest |U*i| (electrical power) so far, at every sample "
                                 "instant (before and after the voltage changes) and step end")
        self.declare("peak_tracking_error", out, variability=account, unit=joint, depends_on=state,
                     getter=self._of_drive(lambda d: d.monitor.peak_error), summary="final",
                     summary_label="peak tracking error",
                     description="Largest |q_ref - q| so far at the drive's sample "
                                 "instants (servo mode; 0 in voltage mode)")

    # -- inputs and parameters with side effects -----------------------------------------
    def _set_tau_load(self, value: float) -> None:
        self.tau_load = value

    def _set_tau_load_rate(self, value: float) -> None:
        self.tau_load_rate = value

    def _set_inertia(self, value: float) -> None:
        self.J_load = value
        self._inertia_end = None

    def _shaft_inertia(self) -> tuple[float, float]:
        """(P + k² J_load [kg·m²], k² J_load_rate [kg·m²/s]): the inertia at the shaft now
        and its rate, for qdd and qddd (after a step until the host sets J_load: the
        inertia continued to the step's end)."""
        load = self.J_load if self._inertia_end is None else self._inertia_end
        k2 = self.k * self.k
        return self.P + k2 * load, k2 * self.J_load_rate

    def _set_q0(self, value: float) -> None:
        # A host that writes every start value writes q0 = 0.0: only another value
        # counts as asking for an explicit start position.
        self.q0 = value
        self.q0_given = value != 0.0

    # -- outputs -----------------------------------------------------------------
    def _starts_at_reference(self) -> bool:
        return self.mode == 1 and bool(self.start_at_reference)

    def _x(self, index: int) -> float:
        if self.drive is None:
            # Before initialization ends: the pose the drive will start at, so that a
            # model fed by q during initialization (the body's gravity load) sees it.
            if index != 0 or not self.k:
                return 0.0
            start = self.q_ref if self._starts_at_reference() else self.q0
            return start / self.k
        return self.drive.x[index]

    def _theta(self) -> float:
        return self._x(0)

    def _omega(self) -> float:
        return self._x(1)

    def _current(self) -> float:
        return self._x(2)

    def _q(self) -> float:
        return self.k * self._x(0)

    def _qd(self) -> float:
        return self.k * self._x(1)

    def _qdd(self) -> float:
        if self.drive is None:
            return 0.0
        load = self.tau_load if self._load_end is None else self._load_end
        return self.k * self.drive.acceleration(load, self._shaft_inertia()[0])

    def _qddd(self) -> float:
        if self.drive is None:
            return 0.0
        if self.drive.mode == 1 and self.drive.samples_done == 0:
            # Before its first sample a servo holds; from that sample on it follows the
            # reference with its feedforward, whose jerk it has right after: the value a
            # model extrapolating the motion from the start needs (the holding value, 0,
            # would reach it one step late, after a jump that no step size removes).
            return self.qddd_ref
        rate = self.tau_load_rate if self._rate_end is None else self._rate_end
        load = self.tau_load if self._load_end is None else self._load_end
        return self.k * self.drive.jerk(rate, load, *self._shaft_inertia())

    def _tau(self) -> float:
        return self.K_M * self._x(2)

    def _force(self) -> float:
        return self.K_M * self._x(2) / self.k if self.k else 0.0

    def _u_applied(self) -> float:
        return self.drive.u_applied if self.drive else 0.0

    def _saturated(self) -> bool:
        return bool(self.drive and self.drive.monitor.saturated)

    def _temperature(self) -> float:
        return self.drive.temperature if self.drive else self.T_ambient

    def _friction_force(self) -> float:
        return self.drive.friction_torque() / self.k if self.drive and self.k else 0.0

    def _stuck(self) -> bool:
        stick = self.drive.stick if self.drive else None
        return bool(stick is not None and stick.stuck)

    def _of_drive(self, read: Callable[[JointDrive], float]) -> Callable[[], float]:
        """A getter of one of the drive's accounts: ``read(drive)``, 0 before there is
        a drive (before initialization ends)."""
        return lambda: read(self.drive) if self.drive else 0.0

    def _reports(self, unit: str, voltage_mode: bool) -> list[SaturationReport]:
        """One message stream per limit, in the order of the drive's monitors."""
        reports = [SaturationReport(unit=unit, voltage_mode=voltage_mode)]
        if not voltage_mode:
            window = self.following_error_window
            reports += [SaturationReport(unit=unit, kind="regeneration", window=window),
                        SaturationReport(unit=unit, kind="following", window=window),
                        SaturationReport(unit=unit, kind="current", i_max=self.I_max),
                        SaturationReport(unit=unit, kind="overcurrent", i_max=self.I_max)]
        return reports + [SaturationReport(unit=unit, kind="thermal", t_max=self.T_max)]

    def _monitors(self) -> list:
        drive = self.drive
        monitors = [drive.monitor]
        if drive.mode == 1:
            monitors += [drive.regeneration, drive.following, drive.current_limit,
                         drive.overcurrent]
        return monitors + [drive.hot]

    # -- life cycle -----------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        self.t_start = float(start_time)

    def check_parameters(self) -> None:
        """Refuse an inconsistent parameter set (in this order: the motor, its limits,
        the optional physics, the servo's timing); warn about a non-passive motor."""
        self._check_motor()
        self._check_limits()
        self._check_optional_physics()
        self._check_servo_timing()

    def _check_motor(self) -> None:
        """The motor's constants, the transmission, the mode and the strategy."""
        for name in ("P", "L", "K_M", "control_period"):
            self.require_positive(name, getattr(self, name))
        for name in ("R", "K_a", "U_max", "bandwidth"):
            self.require_non_negative(name, getattr(self, name))
        for name in ("Q", "q0"):
            self.require_finite(name, getattr(self, name))
        k = self.require_finite("k", self.k)
        if k == 0.0:
            raise ParameterError("k = 0 is not a transmission (q = k*theta)")
        if self.mode not in (0, 1):
            raise ParameterError(f"mode = {self.mode!r} must be 0 (voltage) or 1 (servo)")
        if self.saturation_strategy not in STRATEGIES:
            choices = ", ".join(f"{k} = {v}" for k, v in STRATEGIES.items())
            raise ParameterError(f"saturation_strategy = {self.saturation_strategy!r} must "
                                 f"be one of {choices}")

    def _check_limits(self) -> None:
        """The thermal model, the temperature and current limits, the window."""
        for name in ("R_th", "tau_th", "T_ambient", "alpha_R"):
            self.require_non_negative(name, getattr(self, name))
        if self.tau_th > 0.0 and not self.R_th > 0.0:
            raise ParameterError(f"R_th = {self.R_th!r} must be > 0 with tau_th > 0")
        if not self.T_max > self.T_ambient:  # also NaN; +inf: no limit
            raise ParameterError(f"T_max = {self.T_max!r} K must exceed T_ambient = "
                                 f"{self.T_ambient!r} K")
        if not self.I_max > 0.0:  # also NaN; +inf: no current limit
            raise ParameterError(f"I_max = {self.I_max!r} must be > 0 (inf: no limit)")
        window = self.following_error_window
        if not window > 0.0:  # also NaN; +inf switches the window off
            raise ParameterError(f"following_error_window = {window!r} must be > 0")

    def _check_optional_physics(self) -> None:
        """The controller's model, sensors, friction, counterbalance; passivity."""
        # 0 is "the plant's" for the controller's model and "perfect" for the sensors.
        for name in [f"controller_{n}" for n in CONTROLLER_MODEL] + [
                "encoder_resolution", "current_noise", "friction_viscous",
                "friction_coulomb", "friction_mu", KIND_FRICTION[self.joint_kind]]:
            self.require_non_negative(name, getattr(self, name))
        if not 0.0 < self.screw_efficiency <= 1.0:
            raise ParameterError(f"screw_efficiency = {self.screw_efficiency!r} must be in "
                                 "(0, 1]")
        if not self.stiction_ratio >= 1.0:
            raise ParameterError(f"stiction_ratio = {self.stiction_ratio!r} must be >= 1 "
                                 "(static friction is at least the kinetic)")
        if not 0.0 <= self.counterbalance <= 1.0:
            raise ParameterError(f"counterbalance = {self.counterbalance!r} must be in "
                                 "[0, 1]")
        if self.K_M > self.K_a * (1.0 + PASSIVITY_TOLERANCE):
            self.warn(f"K_M = {self.K_M!r} N.m/A exceeds K_a = {self.K_a!r} V.s/rad: the "
                      "motor is not passive (its shaft delivers K_M/K_a times the power its "
                      "back-EMF draws); a DC machine in SI units has K_M = eta*K_a with a "
                      "transmission efficiency eta <= 1")

    def _check_servo_timing(self) -> None:
        """The control period and the bandwidth it can carry (servo mode)."""
        if self.mode == 1 and self.control_period < MIN_CONTROL_PERIOD:
            raise ParameterError(
                f"control_period = {self.control_period!r} s is shorter than the "
                f"{MIN_CONTROL_PERIOD:g} s that bound a step's work (every 10-ms step would "
                f"take {0.01 / self.control_period:.3g} samples)")
        if self.mode == 1 and self.bandwidth * self.control_period > 0.5:
            raise ParameterError(
                f"bandwidth = {self.bandwidth!r} is too high for control_period = "
                f"{self.control_period!r} (bandwidth*control_period must be <= 0.5)")

    def initialize(self) -> None:
        unit = JOINT_UNITS[self.joint_kind]["q"]
        servo = self.mode == 1
        q_start = self.q0
        if servo:
            if not math.isfinite(self.q_ref):
                raise ParameterError(f"q_ref = {self.q_ref!r} at initialization is not finite")
            mismatch = abs(self.q0 - self.q_ref) > START_POSE_TOLERANCE
            if self.start_at_reference:
                q_start = self.q_ref
                if self.q0_given and mismatch:
                    self.warn(f"q0 = {self.q0!r} {unit} differs from q_ref = {self.q_ref!r} "
                              f"{unit} at initialization; the drive starts at q_ref (set "
                              "start_at_reference = false to start at q0)")
            elif mismatch:
                self.warn(f"start_at_reference = false: the joint starts at q0 = "
                          f"{self.q0!r} {unit}, {abs(self.q0 - self.q_ref):.6g} {unit} from "
                          f"q_ref = {self.q_ref!r} {unit}; expect a jump at t = "
                          f"{self.t_start!r} s")
        params = MotorParameters(P=self.P, Q=self.Q, K_M=self.K_M, K_a=self.K_a,
                                 R=self.R, L=self.L, k=self.k,
                                 B=self.friction_viscous * self.k * self.k)
        believed = {name: getattr(self, f"controller_{name}") or getattr(self, name)
                    for name in CONTROLLER_MODEL}
        controller = MotorParameters(Q=self.Q, k=self.k, B=params.B, **believed)
        lever = self.friction_radius if self.joint_kind == "revolute" else 1.0
        coulomb = FrictionParameters.of_joint(
            self.k, coulomb=self.friction_coulomb, mu=self.friction_mu, lever=lever,
            efficiency=self.screw_efficiency, stiction=self.stiction_ratio)
        self.drive = JointDrive(params, mode=int(self.mode), u_max=self.U_max,
                                bandwidth=self.bandwidth,
                                control_period=self.control_period,
                                theta0=q_start / self.k, t_start=self.t_start,
                                strategy=int(self.saturation_strategy),
                                window=float(self.following_error_window),
                                controller=None if controller == params else controller,
                                i_max=float(self.I_max), r_th=float(self.R_th),
                                tau_th=float(self.tau_th), t_ambient=float(self.T_ambient),
                                t_max=float(self.T_max), alpha_r=float(self.alpha_R),
                                encoder_resolution=float(self.encoder_resolution),
                                current_noise=float(self.current_noise),
                                noise_seed=int(self.noise_seed),
                                coulomb=coulomb if coulomb.active else None,
                                counterbalance=float(self.counterbalance),
                                normal_force=float(self.normal_force))
        self.reports = self._reports(unit, voltage_mode=not servo)
        if not self.P + self.k * self.k * self.J_load > 0.0:  # also NaN
            raise ParameterError(f"J_load = {self.J_load!r} at initialization leaves the "
                                 "shaft no inertia (P + k^2 J_load must be > 0)")
        self.drive.carry(self.k * self.k * self.J_load)
        if servo:
            self.drive.hold_at_rest(self.tau_load)
        # From here qdd and qddd are those of the load the drive holds (not of later
        # inputs): the load of initialization, held, until the first step continues it.
        self._load_end, self._rate_end = float(self.tau_load), float(self.tau_load_rate)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.drive is None or self.failed:
            return False
        inputs = (self.U, self.q_ref, self.qd_ref, self.qdd_ref, self.qddd_ref,
                  self.qdddd_ref, self.qddddd_ref, self.tau_load, self.tau_load_rate,
                  self.tau_load_acc, self.normal_force, self.J_load, self.J_load_rate)
        if not all(map(math.isfinite, inputs)):
            for name, value in zip(STEP_INPUTS, inputs):
                if not math.isfinite(value):
                    self.log(f"input {name} = {value!r} is not finite at "
                             f"t = {current_time!r} s")
                    return False
        # Given at the communication point: the drive moves it onto its grid with the step.
        ref = Reference(self.q_ref, self.qd_ref, self.qdd_ref, self.qddd_ref, current_time,
                        self.qdddd_ref, self.qddddd_ref)
        rate, acc = self.tau_load_rate, self.tau_load_acc
        self.drive.normal_force = self.normal_force
        inertia, inertia_rate = self.J_load, self.J_load_rate
        # The step carries the inertia of its midpoint (second order in the step).
        middle = inertia + 0.5 * step_size * inertia_rate
        if not self.P + self.k * self.k * middle > 0.0:
            self.log(f"J_load = {inertia!r} with J_load_rate = {inertia_rate!r} leaves the "
                     f"shaft no inertia (P + k^2 J_load <= 0) in the step from "
                     f"t = {current_time!r} s")
            return False
        self.drive.carry(self.k * self.k * middle)
        self.drive.advance(current_time, step_size, self.U, ref, self.tau_load, rate, acc)
        if inertia_rate:
            self._inertia_end = inertia + step_size * inertia_rate
        # qdd and qddd from now on: the load as this step continued it to its end.
        self._load_end = self.tau_load + step_size * (rate + 0.5 * step_size * acc)
        self._rate_end = rate + step_size * acc

        for monitor, report in zip(self._monitors(), self.reports):
            events = monitor.events
            if events or report.pending_leave is not None:
                messages = report.feed(events, self.drive.now, self.U_max)
                events.clear()
                for message in messages:
                    self.warn(message)
        return all(math.isfinite(v) for v in self.drive.x)

    def terminate(self) -> None:
        if self.drive is not None:
            for monitor, report in zip(self._monitors(), self.reports):
                for message in report.finish(self.drive.now, monitor):
                    self.warn(message)
