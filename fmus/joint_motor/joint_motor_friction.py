"""Friction and transmission losses of an arm2 joint: equations only, no FMI.

Every quantity here is at the motor shaft (torques in N·m, speeds in rad/s); the FMU
converts the joint-side parameters with the transmission k (q = k·θ: a joint force F
is a shaft torque |k|·F, a joint-side viscous coefficient b is b·k² at the shaft).

Three losses, each opposing the motion:

* **viscous** friction B·ω, linear in the state: it is part of the motor's matrices
  (``MotorParameters.B``) and stepped exactly with them;
* **Coulomb** friction of magnitude ::

      F_c = F_0 + μ_r · |N| + c · |l|,      c = 1/η − 1

  with F_0 a constant part, N the normal force the joint's guide or bearing carries
  (μ_r = μ·r·|k|: the coefficient times the lever, a bearing radius for a revolute
  joint, |k| for a screw), and the lead screw's loss c·|l| proportional to the load
  l = Q + τ_load it carries (η the screw's forward efficiency). Driving the load, the
  motor supplies l + c·l: the efficiency is 1/(1 + c) = η. Driven by the load, the
  motor receives l − c·l: the back-drive efficiency is 1 − c = 2 − 1/η, which is ≤ 0
  for η ≤ 0.5, and such a screw does not move under its load alone (self-locking);
* **stiction**: at rest the joint stays at rest while the torque that would move it,
  |K_M·i − l|, is at most the static friction s·F_c (s ≥ 1, the static/kinetic ratio).

Stick and slip are decided at the drive's sample instants (:meth:`StickSlip.decide`),
and the Coulomb torque is held over the control period like the voltage (zero-order
hold, so the motion between samples is again the linear motor with a constant load):
a joint whose speed reversed (or reached zero) since the last sample has passed
through rest, so its speed is set to zero and it sticks unless the drive torque breaks
it loose. The kinetic energy that reset removes (at most that of one control period's
wrong-way acceleration) is counted as friction loss. A joint held by stiction has
ω = 0 and a fixed angle, and its winding alone is stepped (the motor with K_M = 0).
Only the standard library is used: this module runs inside the FMU.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FrictionParameters:
    """Coulomb friction of one joint at the motor shaft.

    Attributes
    ----------
    coulomb : float
        Constant part F_0 of the Coulomb torque [N·m].
    per_normal : float
        Coulomb torque per newton of normal force, μ·lever [N·m/N].
    screw_loss : float
        c = 1/η − 1 [1]: Coulomb torque per N·m of load carried by the lead screw.
    stiction : float
        Static over kinetic friction [1], >= 1.
    """

    coulomb: float = 0.0
    per_normal: float = 0.0
    screw_loss: float = 0.0
    stiction: float = 1.0

    def __post_init__(self) -> None:
        for name in ("coulomb", "per_normal", "screw_loss"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"friction {name} = {getattr(self, name)!r} must be >= 0")
        if not self.stiction >= 1.0:
            raise ValueError(f"stiction ratio = {self.stiction!r} must be >= 1")

    @classmethod
    def of_joint(cls, k: float, coulomb: float = 0.0, mu: float = 0.0, lever: float = 1.0,
                 efficiency: float = 1.0, stiction: float = 1.0) -> FrictionParameters:
        """The shaft-side friction of a joint described on its own side.

        Parameters
        ----------
        k : float
            Transmission q = k·θ [joint unit per rad], non-zero.
        coulomb : float
            Constant Coulomb force (prismatic) [N] or torque (revolute) [N·m] at the
            joint.
        mu : float
            Friction coefficient of the normal force [1].
        lever : float
            Lever of μ·N at the joint [m] (a bearing's friction radius); 1 for a
            prismatic joint, whose friction force is μ·N itself.
        efficiency : float
            Forward efficiency η of a lead screw, in (0, 1]; 1: no screw loss.
        stiction : float
            Static over kinetic friction [1], >= 1.
        """
        if not 0.0 < efficiency <= 1.0:
            raise ValueError(f"screw efficiency = {efficiency!r} must be in (0, 1]")
        ratio = abs(k)
        return cls(coulomb=coulomb * ratio, per_normal=mu * lever * ratio,
                   screw_loss=1.0 / efficiency - 1.0, stiction=stiction)

    @property
    def active(self) -> bool:
        """True if there is any Coulomb friction."""
        return self.coulomb > 0.0 or self.per_normal > 0.0 or self.screw_loss > 0.0

    def kinetic(self, load: float, normal: float) -> float:
        """Kinetic Coulomb torque F_c [N·m] for the load ``l`` [N·m] at the shaft and
        the normal force ``normal`` [N]."""
        return self.coulomb + self.per_normal * abs(normal) + self.screw_loss * abs(load)

    @staticmethod
    def back_drive_efficiency(efficiency: float) -> float:
        """Back-drive efficiency 2 − 1/η [1] of a screw of forward efficiency η:
        ≤ 0 means self-locking."""
        return 2.0 - 1.0 / efficiency


@dataclass
class StickSlip:
    """Stick or slip of one joint, decided at the drive's samples.

    Attributes
    ----------
    stuck : bool
        The joint is held at rest by static friction.
    direction : int
        Direction of the motion the Coulomb torque opposes: +1, −1, or 0 while stuck.
    torque : float
        Coulomb torque held over the present control period [N·m], direction · F_c
        (positive opposes positive motion, like the load).
    """

    params: FrictionParameters
    stuck: bool = True
    direction: int = 0
    torque: float = 0.0

    def decide(self, omega: float, drive_torque: float, kinetic: float) -> bool:
        """Stick or slip for the control period that starts now.

        Parameters
        ----------
        omega : float
            Motor speed at the sample [rad/s].
        drive_torque : float
            The torque that would accelerate the joint without friction, K_M·i − l
            [N·m], with the speed as it will be after this decision (0 if it stops).
        kinetic : float
            Kinetic Coulomb torque F_c now [N·m] (:meth:`FrictionParameters.kinetic`).

        Returns
        -------
        bool
            True if the joint's speed must be set to zero: it stopped, or reversed
            since the last sample (it passed through rest).
        """
        if kinetic <= 0.0:  # no Coulomb friction now: nothing sticks
            self.stuck, self.torque = False, 0.0
            self.direction = 1 if omega > 0.0 else -1 if omega < 0.0 else 0
            return False
        # Slipping: stopped or reversed against the direction of the last period (none
        # yet after a period without friction: stopped only if at rest).
        stops = not self.stuck and (omega * self.direction <= 0.0 if self.direction
                                    else omega == 0.0)
        if stops:
            self.stuck = True
        if self.stuck:
            if abs(drive_torque) <= self.params.stiction * kinetic:
                self.direction, self.torque = 0, 0.0
                return stops
            self.stuck = False
            self.direction = 1 if drive_torque > 0.0 else -1
        else:
            self.direction = 1 if omega > 0.0 else -1
        self.torque = self.direction * kinetic
        return stops
