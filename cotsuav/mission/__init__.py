"""The brick-wall construction mission (MBZIRC 2020 Challenge 2) on any vehicle backend."""

from .pattern import DEFAULT_PATTERN, parse_pattern, read_pattern
from .runner import Mission, MissionConfig
from .scene import Scene, default_scene, read_scene
from .sensors import CameraSpec, Gripper

__all__ = [
    "DEFAULT_PATTERN",
    "CameraSpec",
    "Gripper",
    "Mission",
    "MissionConfig",
    "Scene",
    "default_scene",
    "parse_pattern",
    "read_pattern",
    "read_scene",
]
