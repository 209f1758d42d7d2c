"""The scene's layers, back to front: background (grid, axes, legend), obstacles with their influence zones and
velocity arrows, the goal zone, the end-effector trail, the arm, the critical point, the collision tint and the
text panel."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .primitives import Painter
from .scene import SceneFrame
from .style import (
    _AXES,
    _BACKGROUND,
    _BASE,
    _COLLISION,
    _CRITICAL,
    _END_EFFECTOR,
    _GOAL,
    _GOAL_ZONE_FILL,
    _GRID,
    _GRID_LABEL,
    _INFLUENCE_EDGE,
    _INFLUENCE_FILL,
    _JOINT_EDGE,
    _JOINT_FILL,
    _OBSTACLE_EDGE,
    _OBSTACLE_FILL,
    _TEXT,
    _TEXT_BAD,
    _TEXT_WARN,
    _TRAIL,
    _TRAIL_CHUNKS,
    _VELOCITY,
    TRAIL_POINTS,
    VELOCITY_ARROW_STEPS,
    _fmt,
    _link_colours,
    _nice_grid_step,
)

if TYPE_CHECKING:
    import pygame


class SceneLayers(Painter):
    """The layers of a :class:`~redundant_avoid_env.rendering.SceneFrame` (a base class of
    :class:`~redundant_avoid_env.rendering.ArmRenderer`, whose canvas, fonts and cached surfaces they use)."""

    _canvas: pygame.Surface | None
    _font: pygame.font.Font | None
    _small_font: pygame.font.Font | None
    _background: pygame.Surface | None
    _background_key: float | None
    _legend: pygame.Surface | None
    _panel: pygame.Surface | None
    _tint: pygame.Surface | None

    def _get_background(self, world_half_width: float) -> pygame.Surface:
        # Grid, axes and legend never change within an episode; redrawing them each frame is the main cost.
        if self._background is not None and self._background_key == world_half_width:
            return self._background
        pg = self._pg
        bg = pg.Surface((self.width, self.height), 0, self._canvas)  # same pixel format: blit is a memcpy
        bg.fill(_BACKGROUND)
        step = _nice_grid_step(world_half_width, min(self.width, self.height))
        span_x = self.width / (2.0 * self._scale)
        span_y = self.height / (2.0 * self._scale)
        for k in range(-int(span_x / step) - 1, int(span_x / step) + 2):
            x = int(round(self._cx + k * step * self._scale))
            pg.draw.line(bg, _AXES if k == 0 else _GRID, (x, 0), (x, self.height), 2 if k == 0 else 1)
        for k in range(-int(span_y / step) - 1, int(span_y / step) + 2):
            y = int(round(self._cy - k * step * self._scale))
            pg.draw.line(bg, _AXES if k == 0 else _GRID, (0, y), (self.width, y), 2 if k == 0 else 1)
        if self._small_font is not None:
            label = self._small_font.render(f"grid {step:g}", True, _GRID_LABEL)
            bg.blit(label, (self.width - label.get_width() - 6, self.height - label.get_height() - 4))
            legend = self._get_legend()
            bg.blit(legend, (6, self.height - legend.get_height() - 6))
        self._background, self._background_key = bg, world_half_width
        return bg

    def _get_legend(self) -> pygame.Surface:
        if self._legend is not None:
            return self._legend
        pg, gfx, font = self._pg, self._pg.gfxdraw, self._small_font
        assert font is not None
        entries = [
            f"obstacle, arrow = velocity x{VELOCITY_ARROW_STEPS:g} steps",
            "influence zone (radius + influence dist.)",
            "goal and tolerance",
            "end-effector and its trail",
            "critical point, avoidance direction",
        ]
        line_h = font.get_linesize()
        labels = [font.render(t, True, _TEXT) for t in entries]
        sw = line_h  # swatch width
        w = sw + 10 + max(lb.get_width() for lb in labels) + 8
        h = line_h * len(labels) + 8
        surf = pg.Surface((w, h), pg.SRCALPHA)
        surf.fill((255, 255, 255, 200))
        r = max(3, line_h // 2 - 2)
        for i, lb in enumerate(labels):
            cy = 4 + i * line_h + line_h // 2
            cx = 4 + sw // 2
            if i == 0:
                gfx.filled_circle(surf, cx, cy, r, _OBSTACLE_FILL)
                gfx.aacircle(surf, cx, cy, r, _OBSTACLE_EDGE)
            elif i == 1:
                gfx.filled_circle(surf, cx, cy, r, (*_INFLUENCE_FILL[:3], 110))
                gfx.aacircle(surf, cx, cy, r, _INFLUENCE_EDGE)
            elif i == 2:
                gfx.aacircle(surf, cx, cy, r, _GOAL)
                gfx.filled_circle(surf, cx, cy, max(2, r // 2), _GOAL)
            elif i == 3:
                pg.draw.line(surf, _TRAIL, (cx - sw // 2, cy + r // 2), (cx, cy), 2)
                gfx.filled_circle(surf, cx, cy, max(2, r - 1), _END_EFFECTOR)
                gfx.aacircle(surf, cx, cy, max(2, r - 1), _JOINT_EDGE)
            else:
                d = max(2, r - 1)
                pts = [(cx, cy - d), (cx + d, cy), (cx, cy + d), (cx - d, cy)]
                gfx.filled_polygon(surf, pts, _CRITICAL)
            surf.blit(lb, (4 + sw + 6, 4 + i * line_h + (line_h - lb.get_height()) // 2))
        self._legend = surf
        return surf

    def _draw_obstacles(self, surf: pygame.Surface, frame: SceneFrame) -> None:
        centers = np.asarray(frame.obstacle_centers, dtype=float).reshape(-1, 2)
        if centers.shape[0] == 0:
            return
        radii = np.asarray(frame.obstacle_radii, dtype=float).reshape(-1)
        vels = np.asarray(frame.obstacle_velocities, dtype=float).reshape(-1, 2)
        active = np.asarray(frame.obstacle_active, dtype=bool).reshape(-1)
        ok = active & np.all(np.isfinite(centers), axis=1) & np.isfinite(radii)
        idx = np.flatnonzero(ok).tolist()
        radii_l = radii.tolist()
        infl = max(0.0, float(frame.influence_distance)) if math.isfinite(frame.influence_distance) else 0.0
        centres_px = [self._ipt(centers[i]) for i in idx]
        # Halos first, in their own pass, so an obstacle's disc is never washed out by a neighbour's halo.
        if infl > 0:
            for i, c in zip(idx, centres_px, strict=True):
                r_zone = (radii_l[i] + infl) * self._scale
                self._disc(surf, c, r_zone, _INFLUENCE_FILL, _INFLUENCE_EDGE)
        for i, c in zip(idx, centres_px, strict=True):
            self._disc(surf, c, max(radii_l[i] * self._scale, 2.0), _OBSTACLE_FILL, _OBSTACLE_EDGE)
        arrow_w = max(2.0, min(4.0, 0.06 * self._scale))
        for i, c in zip(idx, centres_px, strict=True):
            v = vels[i]
            if not np.all(np.isfinite(v)) or not np.any(v != 0.0):
                continue
            a = self._to_px(centers[i]).tolist()
            b = self._to_px(centers[i] + v * VELOCITY_ARROW_STEPS).tolist()
            self._disc(surf, c, arrow_w, _VELOCITY)
            self._arrow(surf, a, b, _VELOCITY, arrow_w)

    def _draw_goal(self, surf: pygame.Surface, frame: SceneFrame) -> None:
        goal = np.asarray(frame.goal, dtype=float).reshape(-1)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            return
        c = self._ipt(goal)
        tol = float(frame.goal_tolerance)
        # A sub-pixel tolerance would vanish; 6 px keeps "there is a target zone" readable.
        r_tol = max(tol * self._scale, 6.0) if math.isfinite(tol) else 6.0
        self._disc(surf, c, r_tol, _GOAL_ZONE_FILL, _GOAL)
        self._ring(surf, c, r_tol, _GOAL, 2)
        self._disc(surf, c, max(3.0, min(6.0, 0.12 * self._scale)), _GOAL)

    def _draw_trail(self, surf: pygame.Surface, frame: SceneFrame) -> None:
        trail = np.asarray(frame.trail, dtype=float).reshape(-1, 2)[-TRAIL_POINTS:]
        trail = trail[np.all(np.isfinite(trail), axis=1)]
        if trail.shape[0] < 2:
            return
        pg = self._pg
        pts = self._to_px(trail)
        bg = np.array(_BACKGROUND, dtype=float)
        fg = np.array(_TRAIL, dtype=float)
        # Older parts fade towards the background so the direction of travel shows. A few chunks (rather
        # than one colour per segment) keep this cheap for long trails.
        n_chunks = min(_TRAIL_CHUNKS, trail.shape[0] - 1)
        bounds = np.linspace(0, trail.shape[0] - 1, n_chunks + 1).round().astype(int)
        for k in range(n_chunks):
            chunk = pts[bounds[k] : bounds[k + 1] + 1]
            if chunk.shape[0] < 2:
                continue
            t = 0.35 + 0.65 * (k + 1) / n_chunks
            colour = tuple(int(v) for v in bg + (fg - bg) * t)
            pg.draw.lines(surf, colour, False, chunk, 2)
            pg.draw.aalines(surf, colour, False, chunk)

    def _arm_width(self) -> float:
        return max(5.0, min(16.0, 0.3 * self._scale))

    def _draw_arm(self, surf: pygame.Surface, frame: SceneFrame) -> None:
        joints = np.asarray(frame.joint_positions, dtype=float)
        if joints.ndim != 2 or joints.shape[1] != 2 or joints.shape[0] < 2:
            raise ValueError(f"joint_positions must have shape (n+1, 2) with n >= 1, got {joints.shape}")
        if not np.all(np.isfinite(joints)):
            return
        pg, gfx = self._pg, self._pg.gfxdraw
        px = self._to_px(joints).tolist()
        width = self._arm_width()
        n = joints.shape[0] - 1

        # Base: a block on a hatched mount reads as "fixed to the ground" at a glance.
        bx, by = int(round(px[0][0])), int(round(px[0][1]))
        half = int(round(width * 1.3))
        mount_y = by + half
        pg.draw.line(surf, _BASE, (bx - 2 * half, mount_y), (bx + 2 * half, mount_y), 2)
        for k in range(-2 * half, 2 * half, max(3, half // 2)):
            pg.draw.aaline(surf, _BASE, (bx + k, mount_y + 1), (bx + k - half // 2, mount_y + half // 2 + 1))
        pg.draw.rect(surf, _BASE, pg.Rect(bx - half, by - half, 2 * half, 2 * half), border_radius=2)

        edge = width + 2.0
        colours = _link_colours(n)
        for k in range(n):
            # A dark outline separates links from the obstacles and halos they cross.
            self._thick_segment(surf, px[k], px[k + 1], edge, _JOINT_EDGE)
        for k in range(n):
            self._thick_segment(surf, px[k], px[k + 1], width, colours[k])

        joint_r = max(2.0, width * 0.45)
        for k in range(1, n):
            c = (int(round(px[k][0])), int(round(px[k][1])))
            self._disc(surf, c, joint_r, _JOINT_FILL, _JOINT_EDGE)
            self._ring(surf, c, joint_r, _JOINT_EDGE, 1)
        gfx.filled_circle(surf, bx, by, max(1, int(joint_r * 0.8)), _JOINT_FILL)

        ee = (int(round(px[-1][0])), int(round(px[-1][1])))
        ee_r = max(4.0, width * 0.75)
        self._disc(surf, ee, ee_r, _END_EFFECTOR, _JOINT_EDGE)
        self._ring(surf, ee, ee_r, _JOINT_EDGE, 2)

    def _draw_critical(self, surf: pygame.Surface, frame: SceneFrame) -> None:
        if frame.critical_point is None:
            return
        cp = np.asarray(frame.critical_point, dtype=float).reshape(-1)
        if cp.shape != (2,) or not np.all(np.isfinite(cp)):
            return
        gfx = self._pg.gfxdraw
        x, y = self._to_px(cp).tolist()
        if frame.avoid_direction is not None:
            d = np.asarray(frame.avoid_direction, dtype=float).reshape(-1)
            norm = float(np.hypot(d[0], d[1])) if d.shape == (2,) else 0.0
            if math.isfinite(norm) and norm > 1e-12:
                # The direction is unit-length by contract, so a fixed on-screen length is the honest choice.
                length = max(30.0, 0.08 * min(self.width, self.height))
                dx, dy = float(d[0]) / norm, float(d[1]) / norm
                self._arrow(surf, (x, y), (x + dx * length, y - dy * length), _CRITICAL, 3.0)  # screen y is down
        s = max(5.0, self._arm_width() * 0.7)

        def diamond_at(size: float) -> list[tuple[int, int]]:
            offsets = ((0, -size), (size, 0), (0, size), (-size, 0))
            return [(int(round(x + dx)), int(round(y + dy))) for dx, dy in offsets]

        # A white rim keeps the marker visible on top of a link of any colour.
        outline, diamond = diamond_at(s + 2), diamond_at(s)
        gfx.filled_polygon(surf, outline, (255, 255, 255))
        gfx.filled_polygon(surf, diamond, _CRITICAL)
        gfx.aapolygon(surf, diamond, _CRITICAL)

    def _draw_collision(self, surf: pygame.Surface) -> None:
        pg = self._pg
        # A cached translucent overlay: reddens the scene without hiding it. (A BLEND_RGB_MULT fill looks the
        # same but is ~10x slower in pygame 2.6.)
        if self._tint is None:
            self._tint = pg.Surface((self.width, self.height), pg.SRCALPHA)
            self._tint.fill((*_COLLISION, 40))
        surf.blit(self._tint, (0, 0))
        border = max(4, min(self.width, self.height) // 60)
        pg.draw.rect(surf, _COLLISION, surf.get_rect(), border)
        if self._font is not None:
            label = self._font.render("COLLISION", True, _COLLISION)
            surf.blit(label, (self.width - label.get_width() - border - 6, border + 6))

    def _draw_text(self, surf: pygame.Surface, frame: SceneFrame) -> None:
        font = self._font
        if font is None:
            return
        clearance = float(frame.min_clearance)
        infl = float(frame.influence_distance)
        if math.isnan(clearance) or clearance <= 0.0:
            clear_colour = _TEXT_BAD
        elif clearance < infl:
            clear_colour = _TEXT_WARN  # inside an influence zone: the avoidance task is active
        else:
            clear_colour = _TEXT
        lines = [
            (f"step {int(frame.step)}", _TEXT),
            (f"goal dist {_fmt(frame.goal_distance)}", _TEXT),
            (f"min clear {_fmt(clearance)}", clear_colour),
            (f"lambda {_fmt(frame.lam, 2)}", _TEXT),
        ]
        rendered = [font.render(text, True, colour) for text, colour in lines]
        line_h = font.get_linesize()
        pw = max(r.get_width() for r in rendered) + 14
        ph = line_h * len(rendered) + 8
        pg = self._pg
        # Panel size depends on the numbers, so the translucent panel is re-made only when it grows.
        panel = self._panel
        if panel is None or panel.get_width() < pw or panel.get_height() != ph:
            panel = pg.Surface((pw + 20, ph), pg.SRCALPHA)
            panel.fill((255, 255, 255, 200))
            self._panel = panel
        surf.blit(panel, (6, 6), pg.Rect(0, 0, pw, ph))
        for i, r in enumerate(rendered):
            surf.blit(r, (13, 10 + i * line_h))
