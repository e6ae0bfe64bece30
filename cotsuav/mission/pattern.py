"""The wall pattern (MBZIRC 2020 Challenge 2): one line of 21 letters per layer.

Each line is three segments of seven bricks, ``R`` red, ``G`` green, ``B`` blue, and each
segment holds exactly 4 red, 2 green and 1 blue (the order is the pattern's). Segment 4 of
every layer holds 2 orange bricks and is not in the file.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigError

SEGMENT_BRICKS = 7
SEGMENTS = 3
LINE_LENGTH = SEGMENTS * SEGMENT_BRICKS
SEGMENT_COUNTS = {"R": 4, "G": 2, "B": 1}
COLOURS = {"R": "red", "G": "green", "B": "blue", "O": "orange"}

#: The built-in pattern: two layers, bricks staggered between layers.
DEFAULT_PATTERN = ("RRGBGRR" * 3, "RGRRBRG" * 3)


def parse_pattern(text: str, name: str = "<pattern>") -> tuple[str, ...]:
    """Check a pattern text and return its lines (upper case)."""
    lines = [ln.strip().upper() for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise ConfigError(f"{name}: empty pattern (expected 2 lines of {LINE_LENGTH} letters)")
    if len(lines) > 2:
        raise ConfigError(f"{name}: {len(lines)} lines; the wall has 2 layers")
    for i, line in enumerate(lines, start=1):
        bad = sorted(set(line) - set(SEGMENT_COUNTS))
        if bad:
            raise ConfigError(f"{name}: line {i}: unknown letter {bad[0]!r} (use R, G, B)")
        if len(line) != LINE_LENGTH:
            raise ConfigError(f"{name}: line {i} has {len(line)} letters, expected {LINE_LENGTH}")
        for s in range(SEGMENTS):
            seg = line[s * SEGMENT_BRICKS : (s + 1) * SEGMENT_BRICKS]
            counts = {c: seg.count(c) for c in SEGMENT_COUNTS}
            if counts != SEGMENT_COUNTS:
                raise ConfigError(
                    f"{name}: line {i} segment {s + 1} has {counts['R']} R, {counts['G']} G, "
                    f"{counts['B']} B; each segment needs 4 R, 2 G, 1 B"
                )
    return tuple(lines)


def read_pattern(path: str | os.PathLike[str] | None) -> tuple[str, ...]:
    """The pattern from a file, or the built-in one for ``None``."""
    if path is None:
        return DEFAULT_PATTERN
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    return parse_pattern(text, str(path))
