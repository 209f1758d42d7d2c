"""Tests of ``redundant_avoid_env.rendering``: image shape and content, lifecycle, lazy pygame import and
headless operation."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from redundant_avoid_env.rendering import ArmRenderer, SceneFrame

REPO_ROOT = Path(__file__).resolve().parents[2]
W, H = 600, 500  # deliberately not square, so a transposed image would have the wrong shape
HALF_WIDTH = 13.0

OBSTACLE = np.array([6.0, 4.0])
INACTIVE_OBSTACLE = np.array([-7.0, -7.0])
GOAL = np.array([-6.0, 6.0])


def world_to_px(p: np.ndarray, width: int = W, height: int = H, half_width: float = HALF_WIDTH) -> tuple[int, int]:
    """Independent re-statement of the documented mapping: (row, col) of world point ``p``."""
    scale = min(width, height) / (2 * half_width)
    col = int(round(width / 2 + p[0] * scale))
    row = int(round(height / 2 - p[1] * scale))
    return row, col


def make_frame(**overrides: object) -> SceneFrame:
    # Six links of length 2, zero configuration: a straight arm along +y from the origin.
    joints = np.zeros((7, 2))
    joints[:, 1] = 2.0 * np.arange(7)
    fields: dict[str, object] = dict(
        joint_positions=joints,
        goal=GOAL.copy(),
        goal_tolerance=0.3,
        obstacle_centers=np.array([OBSTACLE, INACTIVE_OBSTACLE]),
        obstacle_radii=np.array([1.0, 1.0]),
        obstacle_velocities=np.array([[0.05, -0.02], [0.0, 0.0]]),
        obstacle_active=np.array([True, False]),
        influence_distance=1.0,
        critical_point=np.array([0.0, 4.0]),
        avoid_direction=np.array([-1.0, 0.0]),
        trail=np.array([[1.0, 11.0], [0.5, 11.6], [0.0, 12.0]]),
        step=42,
        goal_distance=8.49,
        min_clearance=4.0,
        lam=0.5,
        collision=False,
        world_half_width=HALF_WIDTH,
    )
    fields.update(overrides)
    return SceneFrame(**fields)  # type: ignore[arg-type]


def empty_frame() -> SceneFrame:
    """Same view with nothing in it but the arm; its pixels away from the arm are the background."""
    return make_frame(
        obstacle_centers=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0),
        obstacle_velocities=np.zeros((0, 2)),
        obstacle_active=np.zeros(0, dtype=bool),
        critical_point=None,
        avoid_direction=None,
        trail=np.zeros((0, 2)),
        min_clearance=float("inf"),
    )


@pytest.fixture
def renderer():
    r = ArmRenderer("rgb_array", width=W, height=H)
    yield r
    r.close()


def test_rgb_array_shape_and_dtype(renderer: ArmRenderer) -> None:
    img = renderer.render(make_frame())
    assert isinstance(img, np.ndarray)
    assert img.dtype == np.uint8
    assert img.shape == (H, W, 3)
    assert img.flags.writeable and img.flags.c_contiguous


def test_odd_size_is_not_garbled() -> None:
    # 3 * 101 bytes is not a multiple of 4, so surface rows are padded; the fast raw-memory path must give
    # exactly what pygame's own (slow) RGB export gives.
    import pygame

    r = ArmRenderer("rgb_array", width=101, height=77)
    img = r.render(make_frame())
    assert img is not None and img.shape == (77, 101, 3)
    reference = pygame.image.tobytes(r._canvas, "RGB")
    r.close()
    np.testing.assert_array_equal(img, np.frombuffer(reference, dtype=np.uint8).reshape(77, 101, 3))


def test_obstacle_centre_is_obstacle_coloured(renderer: ArmRenderer) -> None:
    img = renderer.render(make_frame())
    assert img is not None
    background = renderer.render(empty_frame())
    assert background is not None
    row, col = world_to_px(OBSTACLE)
    # The velocity arrow starts at the centre, so sample a few pixels beside it, still well inside the disc.
    red, green, blue = (int(v) for v in img[row + 6, col - 6])
    assert blue > red + 60 and blue > green + 30, (red, green, blue)
    assert not np.array_equal(img[row + 6, col - 6], background[row + 6, col - 6])


def test_influence_zone_is_drawn_outside_the_obstacle(renderer: ArmRenderer) -> None:
    img = renderer.render(make_frame())
    background = renderer.render(empty_frame())
    assert img is not None and background is not None
    # Halfway between the obstacle surface (r = 1) and the zone edge (r = 2), below the centre.
    row, col = world_to_px(OBSTACLE + np.array([0.3, -1.5]))
    assert not np.array_equal(img[row, col], background[row, col])
    red, _, blue = (int(v) for v in img[row, col])
    assert blue > red  # translucent blue on a light background
    # Beyond the zone: untouched.
    row, col = world_to_px(OBSTACLE + np.array([0.3, -2.6]))
    np.testing.assert_array_equal(img[row, col], background[row, col])


def test_goal_is_drawn_red(renderer: ArmRenderer) -> None:
    img = renderer.render(make_frame())
    background = renderer.render(empty_frame())
    assert img is not None and background is not None
    row, col = world_to_px(GOAL)
    red, green, blue = (int(v) for v in img[row, col])
    assert red > green + 80 and red > blue + 80, (red, green, blue)
    # The goal is drawn in the empty frame too, so compare with a frame whose goal is elsewhere.
    moved = renderer.render(make_frame(goal=np.array([6.0, -6.0])))
    assert moved is not None
    assert not np.array_equal(img[row, col], moved[row, col])


def test_arm_is_drawn(renderer: ArmRenderer) -> None:
    img = renderer.render(make_frame())
    no_arm_elsewhere = renderer.render(make_frame(joint_positions=np.array([[8.0, -8.0], [10.0, -8.0]])))
    assert img is not None and no_arm_elsewhere is not None
    row, col = world_to_px(np.array([0.0, 7.0]))  # middle of link 4
    assert not np.array_equal(img[row, col], no_arm_elsewhere[row, col])


def test_collision_frame_differs(renderer: ArmRenderer) -> None:
    calm = renderer.render(make_frame(collision=False))
    hit = renderer.render(make_frame(collision=True))
    assert calm is not None and hit is not None
    changed = np.any(calm != hit, axis=-1)
    assert changed.mean() > 0.05  # a flash, not a few pixels
    red, green, blue = (int(v) for v in hit[H // 2, 1])  # left border
    assert red > green + 80 and red > blue + 80


def test_inactive_obstacle_is_not_drawn(renderer: ArmRenderer) -> None:
    img = renderer.render(make_frame())
    background = renderer.render(empty_frame())
    assert img is not None and background is not None
    row, col = world_to_px(INACTIVE_OBSTACLE)
    # The whole influence zone of the padding obstacle (radius 2 => ~38 px) must be pristine background.
    patch = np.s_[row - 30 : row + 31, col - 30 : col + 31]
    np.testing.assert_array_equal(img[patch], background[patch])
    assert np.all(img[row, col] > 200)  # light background (or a faint grid line), not obstacle blue

    # Control: the same obstacle, activated, is drawn there.
    active = renderer.render(make_frame(obstacle_active=np.array([True, True])))
    assert active is not None
    assert not np.array_equal(active[patch], background[patch])


def test_no_obstacles_and_infinite_clearance(renderer: ArmRenderer) -> None:
    img = renderer.render(empty_frame())
    assert img is not None and img.shape == (H, W, 3)


def test_overlay_text_changes_with_step(renderer: ArmRenderer) -> None:
    a = renderer.render(make_frame(step=1))
    b = renderer.render(make_frame(step=987))
    assert a is not None and b is not None
    top_left = np.s_[0:60, 0:160]
    assert not np.array_equal(a[top_left], b[top_left])
    np.testing.assert_array_equal(a[H // 2 :, W // 2 :], b[H // 2 :, W // 2 :])


def test_returned_images_are_independent(renderer: ArmRenderer) -> None:
    first = renderer.render(make_frame(collision=False))
    kept = first.copy()
    renderer.render(make_frame(collision=True))
    np.testing.assert_array_equal(first, kept)


def test_close_twice_then_render_reopens() -> None:
    r = ArmRenderer("rgb_array", width=W, height=H)
    before = r.render(make_frame())
    r.close()
    r.close()
    after = r.render(make_frame())
    r.close()
    assert after is not None
    np.testing.assert_array_equal(before, after)


@pytest.mark.parametrize("mode", ["rgb", "ansi", "", None, "RGB_ARRAY"])
def test_bad_render_mode(mode: object) -> None:
    with pytest.raises(ValueError, match="render_mode"):
        ArmRenderer(mode)  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs", [dict(width=0), dict(height=-5), dict(width=2.5), dict(height=True)])
def test_bad_size(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="width|height"):
        ArmRenderer("rgb_array", **kwargs)


def test_bad_world_half_width(renderer: ArmRenderer) -> None:
    with pytest.raises(ValueError, match="world_half_width"):
        renderer.render(make_frame(world_half_width=0.0))


def test_font_failure_skips_text(monkeypatch: pytest.MonkeyPatch) -> None:
    import pygame

    def broken_font(*args: object, **kwargs: object) -> None:
        raise RuntimeError("no font for you")

    monkeypatch.setattr(pygame.font, "Font", broken_font)
    r = ArmRenderer("rgb_array", width=W, height=H)
    img = r.render(make_frame())
    r.close()
    assert img is not None and img.shape == (H, W, 3)


def test_missing_pygame_raises_dependency_not_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    from gymnasium.error import DependencyNotInstalled

    # A None entry in sys.modules makes `import pygame` raise ImportError, as if it were not installed.
    monkeypatch.setitem(sys.modules, "pygame", None)
    monkeypatch.setitem(sys.modules, "pygame.gfxdraw", None)
    with pytest.raises(DependencyNotInstalled, match="pip install pygame"):
        ArmRenderer("rgb_array")


def test_frame_is_frozen() -> None:
    frame = make_frame()
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.step = 3  # type: ignore[misc]


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH", "")]))
    env.update(extra)
    return env


def test_import_does_not_import_pygame() -> None:
    out = subprocess.run(
        [sys.executable, "-c", "import sys, redundant_avoid_env.rendering; print('pygame' in sys.modules)"],
        cwd=REPO_ROOT,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert out.stdout.strip().splitlines()[-1] == "False", out.stdout + out.stderr


def test_rgb_array_works_without_display() -> None:
    script = (
        "import sys\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "from test_rendering import make_frame\n"
        "from redundant_avoid_env.rendering import ArmRenderer\n"
        "import pygame\n"
        "r = ArmRenderer('rgb_array', width=320, height=240)\n"
        "img = r.render(make_frame())\n"
        "r.close()\n"
        "assert not pygame.display.get_init(), 'rgb_array must not initialise pygame.display'\n"
        "print(img.shape, img.dtype, int(img.std() > 0))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script, str(Path(__file__).resolve().parent)],
        cwd=REPO_ROOT,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "(240, 320, 3) uint8 1"


def test_human_mode_with_dummy_driver(monkeypatch: pytest.MonkeyPatch) -> None:
    import pygame

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    r = ArmRenderer("human", width=200, height=150, render_fps=1000)
    try:
        assert r.render(make_frame()) is None
        assert r.render(make_frame(collision=True)) is None
        assert pygame.display.get_surface().get_size() == (200, 150)
        r.close()
        assert not pygame.display.get_init()
        r.close()
        assert r.render(make_frame()) is None  # reopens the window
    finally:
        r.close()
