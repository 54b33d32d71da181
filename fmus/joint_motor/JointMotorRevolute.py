"""JointMotorRevolute: the JointMotor slave for a revolute joint (joint unit rad)."""

from __future__ import annotations

from joint_motor_slave import JointMotorSlave


class JointMotorRevolute(JointMotorSlave):
    """Joint motor and drive; q, q_ref, q0 in rad, force in N.m."""

    joint_kind = "revolute"
