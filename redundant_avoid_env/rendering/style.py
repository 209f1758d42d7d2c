"""The renderer's look: render modes, colours and sizes, and the small layout helpers (number format, the links'
colour ramp, the grid spacing)."""

from __future__ import annotations

import math

import numpy as np

RENDER_MODES = ("human", "rgb_array")

# A per-step obstacle velocity is a fraction of a link length; drawn at true length it would vanish
# inside the disc. Scaling by a fixed number of steps keeps arrows comparable across obstacles and frames.
VELOCITY_ARROW_STEPS = 10.0

# gfxdraw takes 16-bit coordinates and overflows beyond; anything this far off-screen is clamped.
_PX_LIMIT = 30_000

_BACKGROUND = (247, 248, 251)
_GRID = (228, 232, 240)
_AXES = (196, 203, 216)
_GRID_LABEL = (150, 156, 170)
_INFLUENCE_FILL = (90, 140, 230, 38)
_INFLUENCE_EDGE = (90, 140, 230, 130)
_OBSTACLE_FILL = (66, 114, 204)
_OBSTACLE_EDGE = (32, 62, 138)
_VELOCITY = (20, 24, 60)
_GOAL = (214, 39, 40)
_GOAL_ZONE_FILL = (214, 39, 40, 40)
_TRAIL = (120, 60, 190)
_TRAIL_CHUNKS = 8
#: The envs keep (and the renderer draws) at most this many recent end-effector positions: one episode's worth,
#: so the cost of a frame stays flat however long an env runs without a reset.
TRAIL_POINTS = 200
_BASE = (60, 64, 72)
_JOINT_FILL = (250, 250, 250)
_JOINT_EDGE = (40, 44, 52)
_END_EFFECTOR = (255, 140, 0)
_CRITICAL = (200, 0, 170)
_COLLISION = (230, 20, 20)
_TEXT = (30, 34, 42)
_TEXT_WARN = (200, 110, 0)
_TEXT_BAD = (210, 20, 20)
# Base-to-tip colour ramp (viridis anchors): distinct per link, yet the order along the chain is obvious.
_LINK_RAMP = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (223, 197, 38)], dtype=float)


def _fmt(value: float, digits: int = 3) -> str:
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{digits}f}"


def _link_colours(n: int) -> list[tuple[int, int, int]]:
    t = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    pos = t * (len(_LINK_RAMP) - 1)
    lo = np.minimum(pos.astype(int), len(_LINK_RAMP) - 2)
    frac = (pos - lo)[:, None]
    rgb = _LINK_RAMP[lo] * (1.0 - frac) + _LINK_RAMP[lo + 1] * frac
    return [tuple(int(round(c)) for c in row) for row in rgb]


def _nice_grid_step(world_half_width: float, pixels: int) -> float:
    # Lines about every 40+ px at a 1-2-5 spacing read as a ruler without turning into noise.
    target = 40.0 * (2.0 * world_half_width) / pixels
    exponent = math.floor(math.log10(target))
    for mult in (1.0, 2.0, 5.0, 10.0):
        step = mult * 10.0**exponent
        if step >= target:
            return step
    return 10.0 ** (exponent + 1)

