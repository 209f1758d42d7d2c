"""Property tests of the analytic controller over every accepted setting (hypothesis): the damped solve never
returns NaN, the joint-speed limit always holds, and a zero residual is exactly the baseline controller.

Settings are drawn over the whole accepted range of :class:`ControllerConfig` (``damping`` 0 or in
``validation.DAMPING_RANGE``) and of the env's geometry (link lengths in ``validation.LINK_LENGTH_RANGE``),
states anywhere, obstacles near the arm (where the avoiding tasks are active and singular configurations live),
for the package's compiled controller and the numpy test oracle (``tests/oracle``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracle import controller as oracle_controller
from oracle.envs import with_oracle_task

from redundant_avoid_env import ControllerConfig, NullSpaceController, PlanarArm, RedundantAvoidEnv
from redundant_avoid_env.arm import joint_positions_batch
from redundant_avoid_env.task import wrap_angle
from redundant_avoid_env.validation import DAMPING_RANGE, LINK_LENGTH_RANGE

PROPERTY_SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

log_uniform = st.floats(np.log10(DAMPING_RANGE[0]), np.log10(DAMPING_RANGE[1])).map(lambda e: float(10.0**e))
damping = st.one_of(st.just(0.0), st.just(DAMPING_RANGE[0]), st.just(DAMPING_RANGE[1]), log_uniform)


@st.composite
def configs(draw: Any) -> ControllerConfig:
    safety = draw(st.floats(0.0, 2.0))
    return ControllerConfig(
        priority=draw(st.sampled_from(["avoid_first", "ee_first"])),
        avoid_task=draw(st.sampled_from(["normal", "full"])),
        lambda_mode=draw(st.sampled_from(["smooth", "constant"])),
        alpha=draw(st.floats(0.0, 5.0)),
        avoid_speed_mode=draw(st.sampled_from(["proximity", "constant"])),
        avoid_speed=draw(st.floats(0.0, 2.0)),
        avoid_gain=draw(st.floats(0.0, 5.0)),
        max_avoid_speed=draw(st.floats(0.0, 2.0)),
        obstacle_feedforward=draw(st.booleans()),
        unilateral=draw(st.booleans()),
        safety_distance=safety,
        influence_distance=safety + draw(st.floats(1e-6, 5.0)),
        ee_speed=draw(st.floats(0.0, 2.0)),
        damping=draw(damping),
        max_joint_speed=draw(st.one_of(st.just(np.inf), st.floats(1e-3, np.pi))),
        checked_points=draw(st.sampled_from(["segments", "every_link", "joints_and_midpoints"])),
        ee_in_null_space=draw(st.sampled_from(["optimal", "projected"])),
    )


@st.composite
def scenes(draw: Any) -> tuple[PlanarArm, dict[str, np.ndarray]]:
    """An arm in range, a batch of states, obstacles on, near or off the arm (some on joints: zero-length normals)."""
    n = draw(st.integers(2, 8))
    scale = 10.0 ** draw(st.floats(np.log10(LINK_LENGTH_RANGE[0]), np.log10(LINK_LENGTH_RANGE[1])))
    ratios = draw(st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n))
    arm = PlanarArm(np.array(ratios) * scale)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    batch, k = 4, draw(st.integers(0, 3))
    q = rng.uniform(-np.pi, np.pi, (batch, n))
    q[0] = 0.0  # stretched: singular end-effector Jacobian
    if draw(st.booleans()):
        q[1] = np.where(np.arange(n) % 2, np.pi, 0.0)  # folded onto itself
    positions = joint_positions_batch(q, arm.link_lengths)
    anchor = positions[:, rng.integers(0, n + 1, (k,)), :] if k else np.zeros((batch, 0, 2))
    centers = anchor + rng.normal(0, 0.3 * scale, (batch, k, 2)) * rng.integers(0, 2, (batch, k, 1))
    radii = rng.uniform(0.01, 0.5, (batch, k)) * scale
    goal = rng.uniform(-1.5, 1.5, (batch, 2)) * arm.reach
    goal[2] = positions[2, -1]  # goal reached: zero end-effector step
    velocities = rng.uniform(-1, 1, (batch, k, 2))
    active = rng.random((batch, k)) < 0.8
    return arm, {"q": q, "goal": goal, "centers": centers, "radii": radii, "velocities": velocities,
                 "active": active}


CONTROLLERS = {"numba": NullSpaceController, "oracle": oracle_controller.NullSpaceController}


@pytest.mark.parametrize("backend", sorted(CONTROLLERS))
@PROPERTY_SETTINGS
@given(config=configs(), scene=scenes())
def test_damped_solve_never_returns_nan_and_the_joint_speed_limit_holds(backend: str, config: ControllerConfig,
                                                                        scene: Any) -> None:
    arm, s = scene
    out = CONTROLLERS[backend](arm, config)(s["q"], s["goal"], s["centers"], s["radii"], s["velocities"],
                                            s["active"])
    for name in ("joint_velocity", "lam", "critical_point", "avoid_direction"):
        assert np.all(np.isfinite(getattr(out, name))), (name, getattr(out, name))
    peak = np.max(np.abs(out.joint_velocity), axis=-1)
    assert np.all(peak <= config.max_joint_speed * (1 + 1e-12)), peak


@st.composite
def env_kwargs(draw: Any) -> dict[str, Any]:
    config = draw(configs())
    return {
        "controller": config.with_(max_joint_speed=np.inf) if draw(st.booleans()) else config,
        "n_obstacles": draw(st.integers(1, 4)),
        "obstacle_radius": draw(st.floats(0.1, 2.0)),
        "max_joint_speed": draw(st.floats(0.01, np.pi)),
        "residual_gate": draw(st.sampled_from(["none", "lambda", "look_ahead"])),
        "scenario": draw(st.sampled_from(["random", "random_report", "arm_blocked", "moving", "failure"])),
    }


@pytest.mark.parametrize("backend", sorted(CONTROLLERS))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kwargs=env_kwargs(), seed=st.integers(0, 2**31 - 1))
def test_zero_residual_is_the_baseline_and_within_the_speed_limit(backend: str, kwargs: dict[str, Any],
                                                                   seed: int) -> None:
    """In residual mode a zero action applies exactly the controller's command (computed here from the state),
    and no step turns a joint faster than ``max_joint_speed``."""
    env = RedundantAvoidEnv(action_mode="residual", **kwargs)
    if backend == "oracle":
        env = with_oracle_task(env)
    env.reset(seed=seed)
    task = env.task
    controller = CONTROLLERS[backend](env.config.arm, env.config.controller_config)
    for _ in range(30):
        q = task.q.copy()
        expected = controller(q, task.goal, task.centers, np.where(task.active, task.radii, 0.0),
                              task.velocities, task.active).joint_velocity
        obs, _, terminated, _, info = env.step(np.zeros(6, np.float32))
        assert np.all(np.isfinite(obs))
        moved = wrap_angle(task.q - q)
        np.testing.assert_allclose(moved, wrap_angle(expected), atol=1e-9)
        assert np.max(np.abs(moved)) <= env.config.max_joint_speed * (1 + 1e-9)
        if terminated:
            break
