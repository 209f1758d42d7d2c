"""Pygame renderer for the redundant-arm obstacle-avoidance environment.

Rendering is kept apart from the dynamics, as in Gymnasium's ``classic_control`` environments: every frame
the environment packs what is worth showing into a plain, frozen :class:`SceneFrame` and passes it to
:meth:`ArmRenderer.render`, so recorded frames can be replayed and the environment never touches pygame.
pygame is imported only when an :class:`ArmRenderer` is created. ``"rgb_array"`` mode draws on an off-screen
surface and never touches ``pygame.display`` (no ``DISPLAY`` or ``SDL_VIDEODRIVER=dummy`` needed); ``"human"``
mode also opens a window. A frame shows the obstacles with their influence zone and velocity arrow
(:data:`VELOCITY_ARROW_STEPS`), the goal zone, the fading end-effector trail, the links coloured base to tip,
the critical point with its avoidance direction, a red tint on collision, and a text panel with a legend.

A package along the renderer's concerns: :mod:`.scene` (:class:`SceneFrame`, what a picture shows), :mod:`.style`
(colours, sizes and the layout helpers), :mod:`.primitives` (anti-aliased discs, rings, bars and arrows in pixel
space), :mod:`.layers` (the scene's layers, back to front) and :mod:`.renderer` (:class:`ArmRenderer`: pygame,
the window, the frame as an array). Every public name is re-exported here.
"""

from __future__ import annotations

from .renderer import ArmRenderer
from .scene import SceneFrame
from .style import RENDER_MODES, TRAIL_POINTS, VELOCITY_ARROW_STEPS

__all__ = ["RENDER_MODES", "VELOCITY_ARROW_STEPS", "ArmRenderer", "SceneFrame", "TRAIL_POINTS"]
