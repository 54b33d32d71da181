"""JointMotorPrismatic: the JointMotor slave for a prismatic joint (joint unit m)."""

from __future__ import annotations

from joint_motor_slave import JointMotorSlave


class JointMotorPrismatic(JointMotorSlave):
    """Joint motor and drive; q, q_ref, q0 in m, force in N."""

    joint_kind = "prismatic"
