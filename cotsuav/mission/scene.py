"""The scene: arena, take-off point, brick pile, construction zone (ENU, metres, degrees).

Brick specification (preliminary MBZIRC 2020 Challenge 2; L x W x H in m, maximum mass):
red 0.30 x 0.20 x 0.20, 1 kg; green 0.60 x 0.20 x 0.20, 1 kg; blue 1.20 x 0.20 x 0.20,
1.5 kg; orange 1.80 x 0.20 x 0.20, 2 kg (carried by two UAVs).

Scene file (JSON), every key optional but ``pile`` entries must be complete::

    {"arena_m": [50, 60],
     "home": [x, y],
     "pile": [{"colour": "red", "x": .., "y": .., "yaw_deg": ..}, ...],
     "wall": {"origin": [x, y], "heading_deg": 0, "segment_gap_m": 1.0}}

``heading_deg`` is the wall's direction, counter-clockwise from East (x). Bricks lie on the
ground (z = 0) in the pile; the wall's first layer stands on the ground.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..fileio import read_json
from .pattern import COLOURS, SEGMENT_BRICKS

BRICKS = {
    "red": {"length_m": 0.30, "mass_kg": 1.0},
    "green": {"length_m": 0.60, "mass_kg": 1.0},
    "blue": {"length_m": 1.20, "mass_kg": 1.5},
    "orange": {"length_m": 1.80, "mass_kg": 2.0},
}
BRICK_WIDTH_M = 0.20
BRICK_HEIGHT_M = 0.20
CHALLENGE_TIME_S = 30 * 60.0


@dataclass(frozen=True)
class Brick:
    """A brick on the pile: colour and pose (centre of its top face at ``z``)."""

    id: int
    colour: str
    x: float
    y: float
    yaw_deg: float = 0.0

    @property
    def mass_kg(self) -> float:
        return BRICKS[self.colour]["mass_kg"]


@dataclass(frozen=True)
class Slot:
    """A place in the wall: layer (0-based), segment (1-4), index in the segment, pose."""

    layer: int
    segment: int
    index: int
    colour: str
    x: float
    y: float
    z_top: float
    yaw_deg: float


@dataclass(frozen=True)
class Scene:
    arena_m: tuple[float, float] = (50.0, 60.0)
    home: tuple[float, float] = (5.0, 5.0)
    pile: tuple[Brick, ...] = field(default_factory=tuple)
    wall_origin: tuple[float, float] = (30.0, 40.0)
    wall_heading_deg: float = 0.0
    segment_gap_m: float = 1.0

    def slots(self, pattern: tuple[str, ...], layers: int) -> list[Slot]:
        """Every slot of the first ``layers`` layers, in building order (orange last)."""
        h = math.radians(self.wall_heading_deg)
        along = np.array([math.cos(h), math.sin(h)])
        origin = np.array(self.wall_origin)
        out: list[Slot] = []
        for layer in range(layers):
            line = pattern[layer]
            offset = 0.0
            for seg in range(4):
                letters = (
                    line[seg * SEGMENT_BRICKS : (seg + 1) * SEGMENT_BRICKS] if seg < 3 else "OO"
                )
                for i, letter in enumerate(letters):
                    colour = COLOURS[letter]
                    length = BRICKS[colour]["length_m"]
                    centre = origin + along * (offset + length / 2)
                    out.append(
                        Slot(
                            layer,
                            seg + 1,
                            i,
                            colour,
                            float(centre[0]),
                            float(centre[1]),
                            (layer + 1) * BRICK_HEIGHT_M,
                            self.wall_heading_deg,
                        )
                    )
                    offset += length
                offset += self.segment_gap_m
        return out


def default_pile(origin: tuple[float, float] = (15.0, 25.0)) -> tuple[Brick, ...]:
    """Enough bricks for two layers, in rows by colour, 0.5 m apart across the rows."""
    rows = (("red", 24), ("green", 12), ("blue", 6), ("orange", 4))
    bricks, k = [], 0
    for r, (colour, count) in enumerate(rows):
        for i in range(count):
            bricks.append(Brick(k, colour, origin[0] + 0.5 * i, origin[1] + 2.5 * r, 0.0))
            k += 1
    return tuple(bricks)


def default_scene() -> Scene:
    return Scene(pile=default_pile())


def read_scene(path: str | os.PathLike[str] | None) -> Scene:
    """A scene from a JSON file (see module docstring), or the built-in one for ``None``."""
    if path is None:
        return default_scene()
    name = str(path)
    raw = read_json(path, ConfigError)
    if not isinstance(raw, dict):
        raise ConfigError(f"{name}: not a JSON object")
    base = default_scene()
    arena = _pair(raw.get("arena_m", base.arena_m), name, "arena_m", positive=True)
    home = _pair(raw.get("home", base.home), name, "home")
    wall = raw.get("wall", {})
    if not isinstance(wall, dict):
        raise ConfigError(f"{name}: 'wall' must be an object")
    origin = _pair(wall.get("origin", base.wall_origin), name, "wall.origin")
    heading = _number(wall.get("heading_deg", base.wall_heading_deg), name, "wall.heading_deg")
    gap = _number(wall.get("segment_gap_m", base.segment_gap_m), name, "wall.segment_gap_m")
    pile_raw = raw.get("pile")
    if pile_raw is None:
        pile = base.pile
    else:
        if not isinstance(pile_raw, list) or not pile_raw:
            raise ConfigError(f"{name}: 'pile' must be a non-empty list of bricks")
        pile = tuple(_brick(i, b, name) for i, b in enumerate(pile_raw))
    scene = Scene(arena, home, pile, origin, heading, gap)
    _check_inside(scene, name)
    return scene


def _number(v: object, name: str, key: str) -> float:
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
        raise ConfigError(f"{name}: '{key}' must be a finite number, got {v!r}")
    return float(v)


def _pair(v: object, name: str, key: str, positive: bool = False) -> tuple[float, float]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise ConfigError(f"{name}: '{key}' must be [x, y], got {v!r}")
    a, b = (_number(x, name, key) for x in v)
    if positive and (a <= 0 or b <= 0):
        raise ConfigError(f"{name}: '{key}' must be positive")
    return (a, b)


def _brick(i: int, b: object, name: str) -> Brick:
    if not isinstance(b, dict):
        raise ConfigError(f"{name}: pile[{i}] is not an object")
    colour = b.get("colour")
    if colour not in BRICKS:
        raise ConfigError(
            f"{name}: pile[{i}]: unknown colour {colour!r} (red, green, blue, orange)"
        )
    for key in ("x", "y"):
        if key not in b:
            raise ConfigError(f"{name}: pile[{i}] lacks '{key}'")
    return Brick(
        i,
        colour,
        _number(b["x"], name, f"pile[{i}].x"),
        _number(b["y"], name, f"pile[{i}].y"),
        _number(b.get("yaw_deg", 0.0), name, f"pile[{i}].yaw_deg"),
    )


def _check_inside(scene: Scene, name: str) -> None:
    w, h = scene.arena_m
    points = [("home", scene.home), ("wall.origin", scene.wall_origin)]
    points += [(f"pile[{b.id}]", (b.x, b.y)) for b in scene.pile]
    for label, (x, y) in points:
        if not (0 <= x <= w and 0 <= y <= h):
            raise ConfigError(
                f"{name}: {label} at ({x:g}, {y:g}) is outside the {w:g} x {h:g} m arena"
            )
