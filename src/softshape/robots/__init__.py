"""Robots as data: description files, validation and the immutable :class:`Robot`."""

from .robot import (
    Chamber,
    Robot,
    RobotFileError,
    Scenario,
    Section,
    builtin_robot_names,
    load_robot,
    robot_from_dict,
)

__all__ = [
    "Chamber",
    "Robot",
    "RobotFileError",
    "Scenario",
    "Section",
    "builtin_robot_names",
    "load_robot",
    "robot_from_dict",
]
