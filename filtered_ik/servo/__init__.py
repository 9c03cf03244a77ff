"""Servo: drive a live arm from streamed commands (twists, pose targets, joint jogs), in real
time, through singularities (docs/servo.md).

    from filtered_ik.servo import Servo, KinematicRobot, Twist, servo_limits
    from filtered_ik.servo import CommandSender  # commands from another process (Servo.listen)
"""

from .channel import ChannelAddress, ChannelCounts, CommandChannel, CommandSender
from .commands import Command, JointJog, PoseTarget, Twist
from .interface import KinematicRobot, RobotInterface, RobotState
from .servo import (
    DEFAULT_ACCELERATION,
    DEFAULT_MAX_LEAD,
    DEFAULT_TIMEOUT,
    DropCounts,
    Servo,
    ServoSnapshot,
    servo_limits,
)
from .stats import RealTimeStats
from .status import ServoStatus

__all__ = [
    "DEFAULT_ACCELERATION",
    "DEFAULT_MAX_LEAD",
    "DEFAULT_TIMEOUT",
    "ChannelAddress",
    "ChannelCounts",
    "Command",
    "CommandChannel",
    "CommandSender",
    "DropCounts",
    "JointJog",
    "KinematicRobot",
    "PoseTarget",
    "RealTimeStats",
    "RobotInterface",
    "RobotState",
    "Servo",
    "ServoSnapshot",
    "ServoStatus",
    "Twist",
    "servo_limits",
]
