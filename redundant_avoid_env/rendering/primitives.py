"""Drawing primitives in pixel space: the world-to-pixel transform, anti-aliased discs, rings, bars and arrows,
clamped to what pygame's gfxdraw can take."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .style import _PX_LIMIT

if TYPE_CHECKING:
    import pygame


class Painter:
    """The primitives :class:`~redundant_avoid_env.rendering.ArmRenderer` draws its layers with (a base class:
    they read the renderer's pygame module, image size and current world-to-pixel scale and centre)."""

    _pg: Any
    width: int
    height: int
    _scale: float
    _cx: float
    _cy: float

    def _to_px(self, points: np.ndarray) -> np.ndarray:
        """World ``(..., 2)`` -> pixel ``(..., 2)`` floats, y flipped so world up is screen up."""
        p = np.asarray(points, dtype=float)
        out = np.empty_like(p)
        out[..., 0] = self._cx + p[..., 0] * self._scale
        out[..., 1] = self._cy - p[..., 1] * self._scale
        return np.clip(out, -_PX_LIMIT, _PX_LIMIT)

    def _ipt(self, point: np.ndarray) -> tuple[int, int]:
        x, y = self._to_px(point).tolist()
        return int(round(x)), int(round(y))

    def _visible(self, centre_px: tuple[int, int], radius_px: float) -> bool:
        x, y = centre_px
        return -radius_px <= x <= self.width + radius_px and -radius_px <= y <= self.height + radius_px

    def _disc(
        self, surf: pygame.Surface, c: tuple[int, int], r: float, colour: tuple, edge: tuple | None = None
    ) -> None:
        gfx = self._pg.gfxdraw
        ri = max(1, min(_PX_LIMIT, int(round(r))))
        if not self._visible(c, ri):
            return
        gfx.filled_circle(surf, c[0], c[1], ri, colour)
        gfx.aacircle(surf, c[0], c[1], ri, edge if edge is not None else colour)

    def _ring(self, surf: pygame.Surface, c: tuple[int, int], r: float, colour: tuple, width: int = 1) -> None:
        gfx = self._pg.gfxdraw
        ri = max(1, min(_PX_LIMIT, int(round(r))))
        if not self._visible(c, ri):
            return
        for k in range(width):
            if ri - k >= 1:
                gfx.aacircle(surf, c[0], c[1], ri - k, colour)

    # The per-primitive helpers below take plain (x, y) float pairs: numpy scalars make round() and
    # arithmetic on a handful of numbers several times slower, and these run dozens of times per frame.

    def _thick_segment(
        self, surf: pygame.Surface, a: Sequence[float], b: Sequence[float], width: float, colour: tuple
    ) -> None:
        """Anti-aliased bar from pixel ``a`` to ``b`` (pygame.draw.line with width has jagged ends)."""
        ax, ay = float(a[0]), float(a[1])
        bx, by = float(b[0]), float(b[1])
        length = math.hypot(bx - ax, by - ay)
        if length < 1e-9:
            return
        k = width / (2.0 * length)
        nx, ny = -(by - ay) * k, (bx - ax) * k
        quad = [
            (int(round(ax + nx)), int(round(ay + ny))),
            (int(round(bx + nx)), int(round(by + ny))),
            (int(round(bx - nx)), int(round(by - ny))),
            (int(round(ax - nx)), int(round(ay - ny))),
        ]
        gfx = self._pg.gfxdraw
        gfx.filled_polygon(surf, quad, colour)
        gfx.aapolygon(surf, quad, colour)

    def _arrow(self, surf: pygame.Surface, a: Sequence[float], b: Sequence[float], colour: tuple, width: float) -> None:
        ax, ay = float(a[0]), float(a[1])
        bx, by = float(b[0]), float(b[1])
        length = math.hypot(bx - ax, by - ay)
        if length < 1.0:
            return
        ux, uy = (bx - ax) / length, (by - ay) / length
        head = min(max(3.0 * width, 8.0), 0.6 * length)
        hx, hy = bx - ux * head, by - uy * head
        # The shaft stops one pixel into the head so the joint shows no gap after rounding.
        self._thick_segment(surf, (ax, ay), (hx + ux, hy + uy), width, colour)
        px, py = -uy * head * 0.5, ux * head * 0.5
        tri = [
            (int(round(bx)), int(round(by))),
            (int(round(hx + px)), int(round(hy + py))),
            (int(round(hx - px)), int(round(hy - py))),
        ]
        gfx = self._pg.gfxdraw
        gfx.filled_polygon(surf, tri, colour)
        gfx.aapolygon(surf, tri, colour)
