"""The pygame renderer: :class:`ArmRenderer` loads pygame lazily, owns the canvas (and in ``"human"`` mode the
window), draws a :class:`~redundant_avoid_env.rendering.SceneFrame` layer by layer and returns it as an array."""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from .. import validation
from .layers import SceneLayers
from .scene import SceneFrame
from .style import RENDER_MODES

if TYPE_CHECKING:
    import pygame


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


class ArmRenderer(SceneLayers):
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
