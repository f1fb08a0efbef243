"""Robots as data: description files, validation and the immutable :class:`RobotDescription`.

The :class:`softshape.Robot` that :func:`softshape.load_robot` returns is a description with
its models (``forward``, ``inverse``): see :mod:`softshape.models.robot`.
"""

from .files import (
    RobotText,
    builtin_robot_names,
    dumps_toml,
    load_robot_description,
    read_robot_text,
    robot_data,
    robot_from_dict,
    robot_to_dict,
    scaled_robot_data,
    write_robot_file,
)
from .robot import Chamber, RobotDescription, RobotFileError, Scenario, Section

__all__ = [
    "Chamber",
    "RobotDescription",
    "RobotFileError",
    "RobotText",
    "Scenario",
    "Section",
    "builtin_robot_names",
    "dumps_toml",
    "load_robot_description",
    "read_robot_text",
    "robot_data",
    "robot_from_dict",
    "robot_to_dict",
    "scaled_robot_data",
    "write_robot_file",
]
