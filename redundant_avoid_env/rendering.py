"""Pygame renderer for the redundant-arm obstacle-avoidance environment.

Rendering is kept apart from the dynamics, as in Gymnasium's ``classic_control`` environments: every frame
the environment packs what is worth showing into a plain, frozen :class:`SceneFrame` and passes it to
:meth:`ArmRenderer.render`, so recorded frames can be replayed and the environment never touches pygame.
pygame is imported only when an :class:`ArmRenderer` is created. ``"rgb_array"`` mode draws on an off-screen
surface and never touches ``pygame.display`` (no ``DISPLAY`` or ``SDL_VIDEODRIVER=dummy`` needed); ``"human"``
mode also opens a window. A frame shows the obstacles with their influence zone and velocity arrow
(:data:`VELOCITY_ARROW_STEPS`), the goal zone, the fading end-effector trail, the links coloured base to tip,
the critical point with its avoidance direction, a red tint on collision, and a text panel with a legend.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from . import validation

if TYPE_CHECKING:
    import pygame

__all__ = ["RENDER_MODES", "VELOCITY_ARROW_STEPS", "ArmRenderer", "SceneFrame"]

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


@dataclass(frozen=True)
class SceneFrame:
    """Everything one picture shows, in world units; built by the environment, read by :class:`ArmRenderer`."""

    joint_positions: np.ndarray  # (n+1, 2) base first, end-effector last, world units
    goal: np.ndarray  # (2,)
    goal_tolerance: float
    obstacle_centers: np.ndarray  # (K, 2)
    obstacle_radii: np.ndarray  # (K,)
    obstacle_velocities: np.ndarray  # (K, 2) world units per step
    obstacle_active: np.ndarray  # (K,) bool; inactive (padding) obstacles are not drawn
    influence_distance: float  # clearance at which avoidance starts: zone radius = radius + influence_distance
    critical_point: np.ndarray | None  # (2,) closest arm point to the most critical obstacle, None if no obstacle near
    avoid_direction: np.ndarray | None  # (2,) unit vector the controller pushes the critical point along
    trail: np.ndarray  # (T, 2) past end-effector positions (T may be 0)
    step: int
    goal_distance: float
    min_clearance: float  # may be +inf when there is no obstacle
    lam: float  # controller priority weight lambda in [0, 1] (may be >1 for report settings)
    collision: bool  # arm intersects an obstacle this step
    world_half_width: float  # the view shows [-w, w] x [-w, w]


def _import_pygame() -> Any:
    # pygame greets on stdout at import; that would pollute scripts that print JSON or CSV.
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
        import pygame.gfxdraw  # noqa: F401  (submodule must be imported explicitly)
    except ImportError as exc:
        raise DependencyNotInstalled(
            'pygame is not installed, run `pip install pygame` (or `pip install "redundant-avoid"`) to render'
        ) from exc
    return pygame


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


_warned_headless = False


def _warn_if_headless(driver: str) -> None:
    """Warn once per process when SDL fell back to a driver without a screen (no display: SDL picks "offscreen"), so
    human mode does not silently show nothing; an explicit ``SDL_VIDEODRIVER`` of that driver is the user's choice."""
    global _warned_headless
    if _warned_headless or driver not in ("offscreen", "dummy"):
        return
    if os.environ.get("SDL_VIDEODRIVER", "").strip().lower() == driver:
        return
    _warned_headless = True
    import warnings

    warnings.warn(f"render_mode='human': no display, SDL fell back to its {driver!r} video driver, so no window is "
                  "shown; use render_mode='rgb_array' (frames as arrays) or set DISPLAY", RuntimeWarning, stacklevel=4)


def _nice_grid_step(world_half_width: float, pixels: int) -> float:
    # Lines about every 40+ px at a 1-2-5 spacing read as a ruler without turning into noise.
    target = 40.0 * (2.0 * world_half_width) / pixels
    exponent = math.floor(math.log10(target))
    for mult in (1.0, 2.0, 5.0, 10.0):
        step = mult * 10.0**exponent
        if step >= target:
            return step
    return 10.0 ** (exponent + 1)


class ArmRenderer:
    """Draws :class:`SceneFrame` records with pygame.

    Args:
        render_mode: ``"rgb_array"`` returns each frame as a ``uint8`` array of shape ``(height, width, 3)``
            and needs no display; ``"human"`` shows it in a window and returns ``None``.
        width: image width in pixels.
        height: image height in pixels.
        render_fps: in ``"human"`` mode, :meth:`render` sleeps so that frames come at most this often.

    The world-to-pixel scale is ``min(width, height) / (2 * world_half_width)`` and the world origin sits in
    the centre of the image, so a non-square image shows extra margin along its longer side.

    :meth:`close` releases the window and pygame resources; it is idempotent. Calling :meth:`render` after
    :meth:`close` transparently re-initialises the renderer (and reopens the window in ``"human"`` mode),
    so an environment may be closed and rendered again without building a new renderer.

    Raises:
        ValueError: on an unknown ``render_mode`` or a non-positive size/fps.
        gymnasium.error.DependencyNotInstalled: if pygame is not installed.
        RuntimeError: in ``"human"`` mode, if no window can be opened (e.g. no display).
    """

    #: Human renderers holding pygame's single, shared display.
    _open_windows = 0

    def __init__(self, render_mode: str, width: int = 600, height: int = 600, render_fps: int = 20) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        self.render_mode = render_mode
        self.width = validation.integer_in_range("width", width, 1)
        self.height = validation.integer_in_range("height", height, 1)
        self.render_fps = validation.integer_in_range("render_fps", render_fps, 1)
        self._pg = _import_pygame()

        self._canvas: pygame.Surface | None = None
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None
        self._font: pygame.font.Font | None = None
        self._small_font: pygame.font.Font | None = None
        self._background: pygame.Surface | None = None
        self._background_key: float | None = None
        self._legend: pygame.Surface | None = None
        self._panel: pygame.Surface | None = None
        self._rgb_out: pygame.Surface | None = None
        self._raw_rgb = False
        self._tint: pygame.Surface | None = None
        self._scale = 1.0
        self._cx = self._cy = 0.0
        self._is_open = False
        self._open()

    # ------------------------------------------------------------------------------------------------
    # lifecycle
    # ------------------------------------------------------------------------------------------------

    def _open(self) -> None:
        pg = self._pg
        # Draw on SDL's native 32-bit layout (blending there is fast), then blit into a 24-bit surface whose
        # bytes are already R, G, B so rgb_array is a memcpy: pygame.image.tobytes(..., "RGB") or surfarray
        # on the 32-bit canvas costs ~3 ms per 600x600 frame, the blit plus copy ~0.4 ms.
        self._canvas = pg.Surface((self.width, self.height))
        self._rgb_out = None
        self._raw_rgb = False
        if self.render_mode == "rgb_array":
            self._rgb_out = pg.Surface((self.width, self.height), 0, 24, (0xFF, 0xFF00, 0xFF0000, 0))
            self._raw_rgb = self._surface_is_raw_rgb(self._rgb_out)
        self._init_fonts()
        if self.render_mode == "human":
            try:
                pg.display.init()
                self._window = pg.display.set_mode((self.width, self.height))
                ArmRenderer._open_windows += 1
            except pg.error as exc:
                raise RuntimeError(
                    f"render_mode='human' could not open a window ({exc}); on a headless machine use "
                    "render_mode='rgb_array', or set SDL_VIDEODRIVER=dummy to run human mode without a screen"
                ) from exc
            pg.display.set_caption("redundant-avoid")
            self._clock = pg.time.Clock()
            _warn_if_headless(pg.display.get_driver())
        self._is_open = True

    @staticmethod
    def _surface_is_raw_rgb(surface: pygame.Surface) -> bool:
        # Mask-to-byte order is platform dependent (endianness, SDL build); verify once instead of assuming.
        surface.set_at((0, 0), (1, 2, 3))
        buf = surface.get_buffer()
        ok = buf.raw[:3] == b"\x01\x02\x03"
        del buf  # the buffer proxy keeps the surface locked until released
        return ok

    def _to_array(self) -> np.ndarray:
        canvas = self._canvas
        assert canvas is not None
        h, w = self.height, self.width
        out = self._rgb_out
        if self._raw_rgb and out is not None:
            out.blit(canvas, (0, 0))
            buf = out.get_buffer()
            pitch = out.get_pitch()  # rows are padded to 4 bytes when 3 * width is not a multiple of 4
            # One copy out of surface memory; the copy (not a view) keeps the image valid, writable and
            # contiguous after the next frame is drawn.
            image = np.frombuffer(buf, dtype=np.uint8).reshape(h, pitch)[:, : 3 * w].reshape(h, w, 3).copy()
            del buf  # the buffer proxy keeps the surface locked until released
            return image
        raw = bytearray(self._pg.image.tobytes(canvas, "RGB"))
        return np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)

    def _init_fonts(self) -> None:
        pg = self._pg
        self._font = self._small_font = None
        size = max(12, round(min(self.width, self.height) / 28))
        try:
            pg.font.init()
            self._font = pg.font.Font(None, size)
            self._small_font = pg.font.Font(None, max(11, round(size * 0.8)))
        except Exception:  # noqa: BLE001 - a missing SDL_ttf/freetype must cost the caption, not the frame
            self._font = self._small_font = None

    def close(self) -> None:
        """Release the window and cached surfaces. Safe to call repeatedly; :meth:`render` reopens."""
        if not self._is_open:
            return
        if self.render_mode == "human" and self._window is not None:
            # pygame has one display per process, shared by every human renderer: shut it down only with the
            # last one (and never pygame.quit(), which would also kill fonts owned by other renderers).
            ArmRenderer._open_windows -= 1
            if ArmRenderer._open_windows <= 0:
                ArmRenderer._open_windows = 0
                self._pg.display.quit()
        self._window = self._clock = None
        self._canvas = self._rgb_out = self._background = self._legend = self._panel = self._tint = None
        self._background_key = None
        self._font = self._small_font = None
        self._is_open = False

    # ------------------------------------------------------------------------------------------------
    # public entry point
    # ------------------------------------------------------------------------------------------------

    def render(self, frame: SceneFrame) -> np.ndarray | None:
        """Draw ``frame``; return the image in ``"rgb_array"`` mode, ``None`` in ``"human"`` mode."""
        if not self._is_open:
            self._open()
        w = float(frame.world_half_width)
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"world_half_width must be finite and > 0, got {frame.world_half_width!r}")
        canvas = self._canvas
        assert canvas is not None
        self._scale = min(self.width, self.height) / (2.0 * w)
        self._cx = self.width / 2.0
        self._cy = self.height / 2.0

        canvas.blit(self._get_background(w), (0, 0))
        self._draw_obstacles(canvas, frame)
        self._draw_goal(canvas, frame)
        self._draw_trail(canvas, frame)
        self._draw_arm(canvas, frame)
        self._draw_critical(canvas, frame)
        if frame.collision:
            self._draw_collision(canvas)
        self._draw_text(canvas, frame)

        if self.render_mode == "human":
            pg = self._pg
            assert self._window is not None and self._clock is not None
            if self._pg.display.get_surface() is None:  # another owner of the shared display resized/quit it
                self._window = self._pg.display.set_mode((self.width, self.height))
            else:
                self._window = self._pg.display.get_surface()
            self._window.blit(canvas, (0, 0))
            # Without pumping, the OS marks the window unresponsive between env steps.
            pg.event.pump()
            pg.display.flip()
            self._clock.tick(self.render_fps)
            return None
        return self._to_array()

    # ------------------------------------------------------------------------------------------------
    # geometry helpers
    # ------------------------------------------------------------------------------------------------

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

    # ------------------------------------------------------------------------------------------------
    # layers, back to front
    # ------------------------------------------------------------------------------------------------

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
