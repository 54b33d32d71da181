"""JointMotor: FMI 2.0 co-simulation slave of one arm2 joint motor and its drive.

FMI plumbing only; the equations are in ``joint_motor_model``.
"""

from __future__ import annotations

import math
from typing import Any

from arm2_fmi import Arm2Slave, ParameterError
from joint_motor_model import JointDrive, MotorParameters, Reference
from pythonfmu import DefaultExperiment

JOINT_UNIT = "joint unit: rad (revolute) or m (prismatic), fixed by k"


class JointMotor(Arm2Slave):
    """DC joint motor of eq. (10)-(12) with a voltage input or a digital servo drive."""

    description = ("Joint DC motor of the arm2 live-line robot, eq. (10)-(19), "
                   "with a digital servo drive")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=15.0, step_size=1e-3)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # Defaults: the paper's motor data, the rotation joint (SPEC §2).
        self.P = 1.105
        self.Q = 0.0
        self.K_M = 1.0
        self.K_a = 0.5
        self.R = 1.0
        self.L = 0.1
        self.k = 1.0
        self.U_max = 24.0
        self.mode = 1
        self.q0 = 0.0
        self.bandwidth = 50.0
        self.control_period = 1e-3
        self.U = 0.0
        self.q_ref = 0.0
        self.qd_ref = 0.0
        self.qdd_ref = 0.0
        self.qddd_ref = 0.0
        self.tau_load = 0.0
        self.drive: JointDrive | None = None
        self.t_start = 0.0

        par = "parameter"
        self.declare("P", par, unit="kg.m2", min=0.0,
                     description="Inertia at the motor shaft (paper's P)")
        self.declare("Q", par, unit="N.m", description="Constant load torque at the shaft")
        self.declare("K_M", par, unit="N.m/A", min=0.0, description="Torque constant")
        self.declare("K_a", par, unit="V.s/rad", min=0.0, description="Back-EMF constant")
        self.declare("R", par, unit="Ohm", min=0.0, description="Armature resistance")
        self.declare("L", par, unit="H", min=0.0, description="Armature inductance")
        self.declare("k", par, description=f"q = k*theta; {JOINT_UNIT} per rad")
        self.declare("U_max", par, unit="V", min=0.0, description="Drive voltage limit")
        self.declare("mode", par, kind="Integer", min=0, max=1,
                     description="0 = voltage input U (open loop), 1 = servo on q_ref")
        self.declare("q0", par, description=f"Initial joint position ({JOINT_UNIT})")
        self.declare("bandwidth", par, unit="1/s", min=0.0,
                     description="Servo closed-loop poles at -bandwidth")
        self.declare("control_period", par, unit="s", min=0.0,
                     description="Drive sample period (zero-order hold)")

        self.declare("U", "input", unit="V", description="Armature voltage (mode 0)")
        self.declare("q_ref", "input", description=f"Reference position ({JOINT_UNIT})")
        self.declare("qd_ref", "input", description="Reference velocity (joint unit/s)")
        self.declare("qdd_ref", "input", description="Reference acceleration (joint unit/s2)")
        self.declare("qddd_ref", "input", description="Reference jerk (joint unit/s3)")
        self.declare("tau_load", "input", unit="N.m",
                     description="External load torque at the motor shaft (opposes motion)")

        out = "output"
        state = ()
        self.declare("theta", out, unit="rad", depends_on=state,
                     getter=lambda: self._x(0), description="Motor angle")
        self.declare("omega", out, unit="rad/s", depends_on=state,
                     getter=lambda: self._x(1), description="Motor speed")
        self.declare("i", out, unit="A", depends_on=state,
                     getter=lambda: self._x(2), description="Armature current")
        self.declare("q", out, depends_on=state, getter=lambda: self.k * self._x(0),
                     description=f"Joint position ({JOINT_UNIT})")
        self.declare("qd", out, depends_on=state, getter=lambda: self.k * self._x(1),
                     description="Joint velocity (joint unit/s)")
        self.declare("qdd", out, depends_on=("tau_load",), getter=self._qdd,
                     description="Joint acceleration (joint unit/s2)")
        self.declare("tau", out, unit="N.m", depends_on=state,
                     getter=lambda: self.K_M * self._x(2), description="Motor torque K_M*i")
        self.declare("force", out, depends_on=state,
                     getter=lambda: self.K_M * self._x(2) / self.k,
                     description="Joint-side drive load K_M*i/k (N prismatic, N.m revolute)")
        self.declare("U_applied", out, unit="V", depends_on=state,
                     getter=lambda: self.drive.u_applied if self.drive else 0.0,
                     description="Armature voltage applied over the last hold")

    # -- outputs -----------------------------------------------------------------
    def _x(self, index: int) -> float:
        if self.drive is None:
            return (self.q0 / self.k if self.k else 0.0) if index == 0 else 0.0
        return self.drive.x[index]

    def _qdd(self) -> float:
        if self.drive is None:
            return 0.0
        return self.k * self.drive.acceleration(self.tau_load)

    # -- life cycle -----------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        self.t_start = float(start_time)

    def check_parameters(self) -> None:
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
        if self.mode == 1 and self.bandwidth * self.control_period > 0.5:
            raise ParameterError(
                f"bandwidth = {self.bandwidth!r} is too high for control_period = "
                f"{self.control_period!r} (bandwidth*control_period must be <= 0.5)")

    def initialize(self) -> None:
        params = MotorParameters(P=self.P, Q=self.Q, K_M=self.K_M, K_a=self.K_a,
                                 R=self.R, L=self.L, k=self.k)
        self.drive = JointDrive(params, mode=int(self.mode), u_max=self.U_max,
                                bandwidth=self.bandwidth,
                                control_period=self.control_period,
                                theta0=self.q0 / self.k, t_start=self.t_start)
        if self.mode == 1:
            self.drive.hold_at_rest(self.tau_load)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.drive is None or self.failed:
            return False
        for name in ("U", "q_ref", "qd_ref", "qdd_ref", "qddd_ref", "tau_load"):
            if not math.isfinite(getattr(self, name)):
                self.log(f"input {name} = {getattr(self, name)!r} is not finite at "
                         f"t = {current_time!r} s")
                return False
        ref = Reference(self.q_ref, self.qd_ref, self.qdd_ref, self.qddd_ref, current_time)
        self.drive.advance(current_time, step_size, self.U, ref, self.tau_load)
        return all(math.isfinite(v) for v in self.drive.x)
