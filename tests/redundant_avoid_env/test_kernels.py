"""The compiled hot path (:mod:`redundant_avoid_env.kernels`, the package's only implementation) against the numpy
oracle under ``tests/oracle/`` (the numpy implementation it replaced).

Per call: every ``ControllerOutput`` field to 1e-9 (float64, absolute; integers exactly) on random batches for a
covering set of ``ControllerConfig`` combinations, several obstacles, inactive slots, and the degenerate geometry
(obstacle centre on a link, on a joint, on the base; stretched arm). Per episode: the single env, the vector env
(autoresets included) and ``BatchedTask`` stepped by the kernels and by the oracle from the same seeds.

Where the two can differ at all: numpy's matmul/solve/SVD sum in BLAS/LAPACK order, the kernels left to right, so
float results differ by rounding (~1e-16). In ``joint_velocity`` mode the controller does not feed back into the
state and whole trajectories are bit-identical; in ``residual`` mode that rounding feeds back (~1e-13 after an
episode), and where two links are exactly equally close to an obstacle (a shared joint) the reported
``critical_link`` may be either -- the tests check that such flips are such ties.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import zlib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from oracle import controller as oracle_controller
from oracle import task as oracle_task
from oracle.envs import with_oracle_task

import redundant_avoid_env  # noqa: F401  (registers the env)
from redundant_avoid_env import kernels
from redundant_avoid_env.arm import PlanarArm, joint_positions_batch
from redundant_avoid_env.controller import ControllerConfig, ControllerOutput, NullSpaceController
from redundant_avoid_env.evaluation import WORKSPACE_HALF_WIDTH
from redundant_avoid_env.obstacles import advance_obstacles
from redundant_avoid_env.scenarios import sample_report_instances
from redundant_avoid_env.task import BatchedTask, RewardWeights

ATOL = 1e-9
ARM = PlanarArm()
REPORT = ControllerConfig.report(1.5, trigger_distance=1.2, obstacle_radius=1.0)


def reference(config: ControllerConfig, *args: object) -> ControllerOutput:
    return ControllerOutput(*oracle_controller.NullSpaceController(ARM, config).from_positions(*args))  # type: ignore


def compiled(config: ControllerConfig, *args: object) -> ControllerOutput:
    return NullSpaceController(ARM, config).from_positions(*args)  # type: ignore[arg-type]


def task_rows(config: ControllerConfig, n_obstacles: int) -> int:
    tasks = n_obstacles * (ARM.n_links if config.checked_points == "every_link" else 1)
    return tasks * (2 if config.avoid_task == "full" else 1)


def ill_posed(config: ControllerConfig) -> bool:
    """Exact pseudo-inverses with ``ee_in_null_space="optimal"`` and ``avoid_first``: ``J_e (I - J_A⁺ J_A)`` is
    exactly rank one whenever the critical point is the end-effector, and whether an SVD keeps its rounding-noise
    second singular value (``~1e-15 s_max``, at the cutoff) decides the command: no two SVDs agree there."""
    return config.damping == 0.0 and config.ee_in_null_space == "optimal" and config.priority == "avoid_first"


def assert_outputs_match(ref: ControllerOutput, out: ControllerOutput, atol: float = ATOL) -> None:
    for name, a, b in zip(ref._fields, ref, out, strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, name
        if a.dtype.kind == "f":
            assert np.array_equal(np.isfinite(a), np.isfinite(b)), name
            assert np.array_equal(a[~np.isfinite(a)], b[~np.isfinite(b)]), name  # the same infinities
            finite = np.isfinite(a)
            error = np.max(np.abs(np.where(finite, a, 0.0) - np.where(finite, b, 0.0)), initial=0.0)
            assert error <= atol, f"{name}: max error {error:.3g}"
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)


def random_batch(rng: np.random.Generator, n_batch: int, n_obstacles: int, inactive: float = 0.25):
    """Arms in random poses; each obstacle near a random point of a different link (some touching, some inside),
    some slots inactive with arbitrary leftovers in them; random goals and velocities."""
    q = rng.uniform(-np.pi, np.pi, (n_batch, ARM.n_joints))
    positions = joint_positions_batch(q, ARM.link_lengths)
    goal = rng.uniform(-11, 11, (n_batch, 2))
    rows = np.arange(n_batch)[:, None]
    links = np.stack([rng.permutation(ARM.n_links)[:n_obstacles] for _ in range(n_batch)]).reshape(n_batch,
                                                                                                    n_obstacles)
    s = rng.uniform(0, 1, (n_batch, n_obstacles, 1))
    on_arm = positions[rows, links] + s * (positions[rows, links + 1] - positions[rows, links])
    centers = on_arm + rng.normal(0.0, 1.0, (n_batch, n_obstacles, 2))
    radii = rng.uniform(0.2, 0.9, (n_batch, n_obstacles))
    velocities = rng.normal(0.0, 0.1, (n_batch, n_obstacles, 2))
    active = rng.random((n_batch, n_obstacles)) >= inactive
    return positions, goal, centers, radii, velocities, active


def covering_configs() -> list[ControllerConfig]:
    """The defaults, the report's controller, every option flipped alone, and a fixed sample of combinations."""
    choices = {
        "priority": ("avoid_first", "ee_first"),
        "avoid_task": ("normal", "full"),
        "lambda_mode": ("smooth", "constant"),
        "avoid_speed_mode": ("proximity", "constant"),
        "unilateral": (True, False),
        "obstacle_feedforward": (True, False),
        "checked_points": ("segments", "joints_and_midpoints", "every_link"),
        "ee_in_null_space": ("projected", "optimal"),
        "damping": (0.05, 0.0),
    }
    configs = [ControllerConfig(), REPORT, ControllerConfig(max_joint_speed=np.inf, alpha=0.3)]
    for name, values in choices.items():
        configs += [ControllerConfig().with_(**{name: v}) for v in values[1:]]
    combos = list(itertools.product(*choices.values()))
    pick = np.random.default_rng(12345).choice(len(combos), size=40, replace=False)
    configs += [ControllerConfig(**dict(zip(choices, combos[i], strict=True))) for i in pick]
    return configs


CONFIGS = covering_configs()


def config_id(config: ControllerConfig) -> str:
    default = ControllerConfig()
    changed = [f"{f}={getattr(config, f)}" for f in default.__dataclass_fields__ if getattr(config, f) !=
               getattr(default, f)]
    return ",".join(changed) or "default"


# ----------------------------------------------------------------------------------------------------------
# The controller kernel
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("config", CONFIGS, ids=config_id)
def test_controller_kernel_matches_numpy_on_random_batches(config: ControllerConfig) -> None:
    rng = np.random.default_rng(zlib.crc32(config_id(config).encode()))
    for n_obstacles in (0, 1, 2, 3):
        batch = random_batch(rng, 96, n_obstacles)
        if ill_posed(config) and n_obstacles:
            assert np.all(np.isfinite(compiled(config, *batch).joint_velocity))
            continue
        if config.damping == 0.0 and task_rows(config, n_obstacles) > 2:
            # Exact pseudo-inverses of 3+ rows: where the rows are dependent to ~1e-15 (two critical points on one
            # link) whether a singular value survives numpy's cutoff is rounding; the command then jumps.
            ref, out = reference(config, *batch), compiled(config, *batch)
            error = np.max(np.abs(ref.joint_velocity - out.joint_velocity), axis=1)
            assert np.all(np.isfinite(out.joint_velocity)) and np.mean(error > ATOL) <= 0.03, np.sort(error)[-5:]
            keep = error <= ATOL
            assert_outputs_match(ControllerOutput(*(x[keep] for x in ref)), ControllerOutput(*(x[keep] for x in out)))
            continue
        assert_outputs_match(reference(config, *batch), compiled(config, *batch))
        # Without obstacle velocities (feedforward off by absence) and every slot inactive.
        no_velocity = batch[:4] + (None,) + batch[5:]
        assert_outputs_match(reference(config, *no_velocity), compiled(config, *no_velocity))
        all_inactive = batch[:5] + (np.zeros_like(batch[5]),)
        assert_outputs_match(reference(config, *all_inactive), compiled(config, *all_inactive))


@pytest.mark.parametrize("config", [ControllerConfig(), ControllerConfig(checked_points="every_link"), REPORT],
                         ids=config_id)
def test_controller_in_reused_work_buffers_is_the_controller(config: ControllerConfig) -> None:
    """controller_batch_in, one workspace reused over calls (as the route rollout reuses it at every step) and over
    a subset of rows: each call's outputs are controller_batch's on those rows, whatever the buffers held."""
    rng = np.random.default_rng(2024)
    controller = NullSpaceController(ARM, config)
    n_batch, k_obs = 32, 3
    work = kernels.controller_workspace(ARM.n_joints, k_obs, config.checked_points == "every_link")
    for call in range(4):
        positions, goal, centers, radii, velocities, active = random_batch(rng, n_batch, k_obs)
        rows = np.arange(n_batch) if call % 2 == 0 else np.sort(rng.choice(n_batch, 11, replace=False))
        expect = [np.zeros((n_batch, ARM.n_joints)), np.zeros(n_batch), np.zeros(n_batch, dtype=np.int64),
                  np.zeros(n_batch, dtype=np.int64), np.zeros((n_batch, 2)), np.zeros((n_batch, 2)),
                  np.zeros((n_batch, ARM.n_joints, k_obs))]
        got = [np.full_like(a, 7) for a in expect]  # what the rows not asked for keep
        kernels.controller_batch(positions, goal, centers, radii, velocities, True, active, controller.params,
                                 *expect)
        kernels.controller_batch_in(work, rows, positions, goal, centers, radii, velocities, True, active,
                                    controller.params, *got)
        others = np.setdiff1d(np.arange(n_batch), rows)
        for a, b in zip(expect, got, strict=True):
            np.testing.assert_array_equal(b[rows], a[rows])
            assert np.all(b[others] == 7)


def special_geometry() -> tuple:
    """Rows of degenerate geometry: obstacle centre exactly on a link, on a joint, on the base, at the end-effector;
    a stretched arm (q = 0, singular) with the goal beyond reach, along the arm, and behind the base."""
    q = np.zeros((12, ARM.n_joints))
    q[:6] = np.deg2rad([60.0, 0.0, 0.0, -30.0, 0.0, -30.0])  # the report's start
    q[6:] = 0.0  # stretched along +y
    q[9] = np.deg2rad([0, 0, 0, 0, 0, 90.0])
    positions = joint_positions_batch(q, ARM.link_lengths)
    on_link = positions[:, 2] + 0.3 * (positions[:, 3] - positions[:, 2])
    centers = np.stack([
        on_link[0], positions[1, 3], np.zeros(2), positions[3, -1], on_link[4], positions[5, 1],
        on_link[6], np.zeros(2), positions[8, 4], positions[9, -1], np.array([0.0, 6.0]), np.array([0.3, 11.5]),
    ])[:, None, :]
    second = centers[:, 0] + np.array([0.9, -0.4])  # a second obstacle near the first
    centers = np.concatenate((centers, second[:, None, :]), axis=1)
    goal = np.array([[2.5, -7.5]] * 6 + [[0.0, 14.0], [0.0, 6.0], [0.0, -5.0], [3.0, 10.0], [0.0, 12.0],
                                         [-0.1, 13.0]])
    radii = np.full((12, 2), 0.5)
    velocities = np.tile(np.array([[0.1, -0.05], [0.0, 0.0]]), (12, 1, 1))
    active = np.ones((12, 2), dtype=bool)
    active[4, 1] = False
    return positions, goal, centers, radii, velocities, active


@pytest.mark.parametrize("config", [
    ControllerConfig(), REPORT, ControllerConfig.report(0.05), ControllerConfig(avoid_task="full"),
    ControllerConfig(priority="ee_first", damping=0.0), ControllerConfig(checked_points="joints_and_midpoints"),
    ControllerConfig(checked_points="every_link"), ControllerConfig(ee_in_null_space="optimal"),
    ControllerConfig(unilateral=False, lambda_mode="constant", damping=0.0),
], ids=config_id)
def test_controller_kernel_matches_numpy_on_degenerate_geometry(config: ControllerConfig) -> None:
    batch = special_geometry()
    for k in (1, 2):
        sliced = (batch[0], batch[1], batch[2][:, :k], batch[3][:, :k], batch[4][:, :k], batch[5][:, :k])
        ref, out = reference(config, *sliced), compiled(config, *sliced)
        assert_outputs_match(ref, out)
        assert np.all(np.isfinite(out.joint_velocity))


def test_report_controller_matches_numpy_along_table1_rollouts() -> None:
    """Frame by frame on the states a Table-1 rollout visits (damping 0: rank-one critical-point Jacobians at the
    base and joints, near-singular stretched arms): the per-step command, fed from the numpy trajectory."""
    instances = sample_report_instances(np.random.default_rng(3), 200)
    q, centers, velocities = instances.q0.copy(), instances.centers.copy(), instances.velocities.copy()
    active = np.ones(instances.radii.shape, dtype=bool)
    for _ in range(40):
        positions = joint_positions_batch(q, ARM.link_lengths)
        args = (positions, instances.goal, centers, instances.radii, velocities, active)
        ref, out = reference(REPORT, *args), compiled(REPORT, *args)
        assert_outputs_match(ref, out, atol=1e-9 * max(1.0, float(np.max(np.abs(ref.joint_velocity)))))
        q = q + ref.joint_velocity
        centers, velocities = advance_obstacles(centers, velocities, instances.radii, WORKSPACE_HALF_WIDTH)


def test_exact_pseudo_inverse_of_many_rows_matches_numpy_svd() -> None:
    """``damping = 0`` with more than two task rows (one-sided Jacobi over every row pair) and rank-deficient
    rows: the Moore–Penrose inverse as numpy's SVD gives it, with numpy's cutoff."""
    rng = np.random.default_rng(4)
    for m in (3, 4, 6, 8):
        for rank in (m, max(m - 2, 1)):
            jac = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, ARM.n_joints))
            out = np.empty((ARM.n_joints, m))
            kernels.damped_pseudo_inverse(jac, m, ARM.n_joints, 0.0, out, np.empty((m, m)), np.empty((m, 6)),
                                          np.empty((m, 7)), np.empty((m, m)))
            np.testing.assert_allclose(out, np.linalg.pinv(jac), atol=1e-9)
            damped = np.empty((ARM.n_joints, m))
            kernels.damped_pseudo_inverse(jac, m, ARM.n_joints, 0.1, damped, np.empty((m, m)), np.empty((m, 6)),
                                          np.empty((m, 7)), np.empty((m, m)))
            np.testing.assert_allclose(damped, jac.T @ np.linalg.inv(jac @ jac.T + 0.01 * np.eye(m)), atol=1e-9)


def test_kernels_are_not_fooled_by_odd_inputs() -> None:
    """Broadcastable or oddly typed arguments are converted: same result as the reference."""
    positions, goal, centers, radii, velocities, active = random_batch(np.random.default_rng(1), 8, 2)
    config = ControllerConfig()
    assert_outputs_match(reference(config, positions, np.broadcast_to(goal[0], goal.shape), centers, radii,
                                   velocities, active),
                         compiled(config, positions, goal[0], centers, radii, velocities, active))
    odd = (np.asfortranarray(positions), goal.astype(np.float32), centers[:, ::-1][:, ::-1], radii.astype(np.float32),
           velocities, active.astype(np.int64))
    assert_outputs_match(reference(config, *odd), compiled(config, *odd))


# ----------------------------------------------------------------------------------------------------------
# BatchedTask: step, refresh, observe, load
# ----------------------------------------------------------------------------------------------------------


def make_task(backend: str, n_envs: int, n_obstacles: int, action_mode: str, config: ControllerConfig,
              **kwargs: object) -> BatchedTask:
    """The package's task (``backend="numba"``) or the oracle's (``"numpy"``)."""
    config = config.with_(max_joint_speed=min(config.max_joint_speed, 0.2))
    if backend == "numpy":
        task_type, controller = oracle_task.BatchedTask, oracle_controller.NullSpaceController(ARM, config)
    else:
        task_type, controller = BatchedTask, NullSpaceController(ARM, config)
    return task_type(
        arm=ARM, controller=controller,
        n_envs=n_envs, n_obstacles=n_obstacles, action_mode=action_mode, max_joint_speed=0.2,
        residual_scale=float(kwargs.get("residual_scale", 0.5)), goal_tolerance=float(kwargs.get("tolerance", 0.1)),
        terminate_on_collision=bool(kwargs.get("terminate", False)), reward_weights=RewardWeights(),
        workspace_half_width=float(kwargs.get("half_width", 15.0)), base_keepout=float(kwargs.get("keepout", 1.0)),
        max_radius=3.0, residual_gate=str(kwargs.get("gate", "none")),
        link_features=bool(kwargs.get("features", False)),
    )


def sync(fast: BatchedTask, ref: oracle_task.BatchedTask) -> None:
    """Write the reference's state into the compiled task's state arrays (their views of its packs)."""
    for name in ("q", "centers", "velocities", "positions", "goal_distance", "episode_min_clearance",
                 "previous_command", "path_length"):
        getattr(fast, name)[...] = getattr(ref, name)
    fast_control, ref_control = fast.control, ref.control
    assert fast_control is not None and ref_control is not None
    for a, b in zip(fast_control, ref_control, strict=True):
        a[...] = b


def task_instances(rng: np.random.Generator, n_envs: int, n_obstacles: int, half_width: float):
    """Instances with fewer obstacles than slots in some rows; fast obstacles near the walls and some aimed at the
    base, so that wall and keep-out bounces happen."""
    from redundant_avoid_env.scenarios import Instance

    out = []
    for i in range(n_envs):
        k = int(rng.integers(0, n_obstacles + 1)) if i % 3 == 0 else n_obstacles
        centers = rng.uniform(-half_width + 1, half_width - 1, (k, 2))
        velocities = rng.normal(0, 0.6, (k, 2))
        if i % 4 == 1 and k:
            centers[0] = [0.0, 3.0]
            velocities[0] = [0.0, -0.7]  # straight at the base: keep-out bounce
        out.append(Instance(rng.uniform(-np.pi, np.pi, ARM.n_joints), rng.uniform(-9, 9, 2), centers, velocities,
                            rng.uniform(0.3, 2.0, k)))
    return out


def assert_close(x: object, y: object, atol: float, name: str = "") -> None:
    x, y = np.asarray(x), np.asarray(y)
    assert x.dtype == y.dtype and x.shape == y.shape, name
    if x.dtype.kind == "f":
        np.testing.assert_allclose(x, y, atol=atol, rtol=0, err_msg=name)
    else:
        np.testing.assert_array_equal(x, y, err_msg=name)


def assert_tasks_match(a: BatchedTask, b: BatchedTask, atol: float) -> None:
    for name in ("q", "goal", "centers", "velocities", "radii", "active", "keepout", "elapsed", "collided",
                 "n_collisions", "episode_min_clearance", "path_length", "previous_command", "goal_distance",
                 "positions"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, atol=atol, rtol=0, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.control is not None and b.control is not None
    assert_outputs_match(a.control, b.control, atol=max(atol, ATOL))
    obs_a, obs_b = a.observe(), b.observe()
    assert obs_a.dtype == obs_b.dtype == np.float32
    np.testing.assert_allclose(obs_a, obs_b, atol=max(atol, 1e-6), rtol=0)


@pytest.mark.parametrize(("action_mode", "n_obstacles", "config", "kwargs"), [
    ("joint_velocity", 1, ControllerConfig(), {}),
    ("joint_velocity", 3, ControllerConfig(checked_points="every_link"), {"terminate": True, "keepout": 2.0}),
    ("joint_velocity", 0, ControllerConfig(), {}),
    ("residual", 2, ControllerConfig(), {"half_width": 8.0}),
    ("residual", 1, ControllerConfig(avoid_task="full", priority="ee_first"), {"keepout": 0.0, "tolerance": 0.5}),
    ("residual", 2, REPORT.with_(max_joint_speed=0.2), {"residual_scale": 1.5}),
    ("residual", 2, ControllerConfig(), {"gate": "look_ahead", "features": True}),
    ("residual", 3, ControllerConfig(), {"gate": "lambda", "features": True}),
], ids=["jv-default", "jv-every-link-3", "jv-no-obstacles", "res-walls", "res-full-ee-first", "res-report",
        "res-look-ahead-features", "res-lambda-features-3"])
def test_batched_task_step_matches_numpy(action_mode: str, n_obstacles: int, config: ControllerConfig,
                                         kwargs: dict) -> None:
    """Step by step from identical states (the compiled task is re-synced to the oracle after each comparison, so
    that every step is checked from exactly the reference state), with loads of new rows in between."""
    rng = np.random.default_rng(7)
    n_envs = 12
    ref = make_task("numpy", n_envs, n_obstacles, action_mode, config, **kwargs)
    fast = make_task("numba", n_envs, n_obstacles, action_mode, config, **kwargs)
    instances = task_instances(rng, n_envs, n_obstacles, float(kwargs.get("half_width", 15.0)))
    ref.load(slice(None), instances)
    fast.load(slice(None), instances)
    assert_tasks_match(ref, fast, atol=0.0 if action_mode == "joint_velocity" else ATOL)
    for step in range(60):
        action = rng.uniform(-1.3, 1.3, (n_envs, ARM.n_joints))  # some outside [-1, 1]: clipped
        r_ref, t_ref, i_ref = ref.step(action)
        r_fast, t_fast, i_fast = fast.step(action)
        np.testing.assert_allclose(r_ref, r_fast, atol=ATOL, rtol=0)
        np.testing.assert_array_equal(t_ref, t_fast)
        assert sorted(i_ref) == sorted(i_fast)
        for key in i_ref:
            assert_close(i_ref[key], i_fast[key], ATOL, key)
        assert_tasks_match(ref, fast, atol=ATOL)
        if step % 7 == 3:  # new episodes in some rows, as the vector env's autoreset does
            rows = rng.choice(n_envs, size=3, replace=False)
            new = task_instances(rng, 3, n_obstacles, float(kwargs.get("half_width", 15.0)))
            ref.load(rows, new)
            fast.load(rows, new)
            assert_tasks_match(ref, fast, atol=ATOL)
        sync(fast, ref)


def test_batched_task_returns_fresh_arrays() -> None:
    """As the numpy code: a step's info arrays are not aliased to the state, nor reused by the next step."""
    task = make_task("numba", 3, 1, "residual", ControllerConfig())
    task.load(slice(None), task_instances(np.random.default_rng(0), 3, 1, 15.0))
    _, _, info = task.step(np.zeros((3, ARM.n_joints)))
    snapshot = {k: v.copy() for k, v in info.items()}
    q_before = task.q
    task.step(np.ones((3, ARM.n_joints)))
    for key, value in info.items():
        np.testing.assert_array_equal(value, snapshot[key], err_msg=key)
    assert task.q is not q_before
    assert not np.shares_memory(info["goal_distance"], task.goal_distance)
    assert not np.shares_memory(info["episode_min_clearance"], task.episode_min_clearance)


# ----------------------------------------------------------------------------------------------------------
# Whole episodes through Gymnasium
# ----------------------------------------------------------------------------------------------------------


def run_single_env(backend: str, steps: int, seed: int, **kwargs: object) -> list:
    if True:
        env = gym.make("RedundantAvoid-v0", **kwargs)
        if backend == "numpy":
            with_oracle_task(env)
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        records = [("reset", obs, info, None)]
        for _ in range(steps):
            clearances = env.unwrapped.task.control.link_clearances[0].copy()
            action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            records.append(("step", obs, (reward, terminated, truncated, info), clearances))
            if terminated or truncated:
                obs, info = env.reset()
                records.append(("reset", obs, info, None))
        env.close()
        return records


def assert_info_match(a: dict, b: dict, atol: float, clearances: np.ndarray | None) -> None:
    assert list(a) == list(b)
    for key in a:
        x, y = a[key], b[key]
        assert type(x) is type(y), key
        if key == "critical_link" and x != y:
            # Two links equally close to the critical obstacle (a shared joint): either is the closest.
            assert clearances is not None and x >= 0 and y >= 0, (x, y)
            assert np.min(np.abs(clearances[x] - clearances[y])) < 1e-9, (x, y, clearances)
        elif isinstance(x, (float, np.ndarray)):
            np.testing.assert_allclose(x, y, atol=atol, rtol=0, err_msg=key)
        else:
            assert x == y, key


@pytest.mark.parametrize(("kwargs", "exact", "atol"), [
    ({"action_mode": "joint_velocity"}, True, ATOL),
    ({"action_mode": "joint_velocity", "n_obstacles": 3, "obstacle_speed_range": (0.3, 0.6)}, True, ATOL),
    ({"action_mode": "joint_velocity", "scenario": "moving_crossing", "terminate_on_collision": True}, True, ATOL),
    ({"action_mode": "residual"}, False, ATOL),
    ({"action_mode": "residual", "n_obstacles": 2, "terminate_on_collision": True}, False, ATOL),
    ({"action_mode": "residual", "n_obstacles": 0, "residual_scale": 0.2}, False, ATOL),
    ({"action_mode": "residual", "n_obstacles": 2, "link_features": True, "proximity_penalty": 1.0}, False, ATOL),
    # Undamped pseudo-inverses (damping 0) amplify the ~1e-16 rounding differences of every step in closed loop:
    # ~1e-9 after 260 steps. The per-step agreement on such states is checked to 1e-9 above.
    ({"action_mode": "residual", "scenario": "on_path", "controller": ControllerConfig.report(1.5)}, False, 1e-7),
], ids=["jv", "jv-3-fast", "jv-moving-crossing", "res", "res-2-terminate", "res-no-obstacles", "res-link-features",
        "res-report"])
def test_single_env_episodes_match_numpy(kwargs: dict, exact: bool, atol: float) -> None:
    """obs, reward, terminated, truncated and every info entry along ~2 episodes with resets. In joint_velocity
    mode the state is bit-identical (only the reported controller command carries rounding)."""
    ref = run_single_env("numpy", 260, 11, **kwargs)
    fast = run_single_env("numba", 260, 11, **kwargs)
    assert [r[0] for r in ref] == [r[0] for r in fast]
    for (kind, obs_a, rest_a, clearances), (_, obs_b, rest_b, _) in zip(ref, fast, strict=True):
        assert obs_a.dtype == obs_b.dtype == np.float32
        if exact:
            np.testing.assert_array_equal(obs_a, obs_b)
        else:
            np.testing.assert_allclose(obs_a, obs_b, atol=1e-6, rtol=0)  # float32 of values equal to ~1e-13
        if kind == "reset":
            assert_info_match(rest_a, rest_b, 0.0 if exact else atol, None)
            continue
        (reward_a, term_a, trunc_a, info_a), (reward_b, term_b, trunc_b, info_b) = rest_a, rest_b
        assert (term_a, trunc_a) == (term_b, trunc_b)
        assert reward_a == reward_b if exact else abs(reward_a - reward_b) <= atol
        assert_info_match(info_a, info_b, atol, clearances)


def test_vector_env_episodes_match_numpy() -> None:
    """Autoreset included (past the 200-step truncation): observations, rewards, flags, infos, final_obs/info."""
    def run(backend: str) -> list:
        if True:
            env = gym.make_vec("RedundantAvoid-v0", num_envs=5, vectorization_mode="vector_entry_point",
                               n_obstacles=2, action_mode="joint_velocity", autoreset_mode="SameStep")
            if backend == "numpy":
                with_oracle_task(env)
            rng = np.random.default_rng(2)
            records = [env.reset(seed=5)]
            for _ in range(215):
                records.append(env.step(rng.uniform(-1, 1, (5, ARM.n_joints)).astype(np.float32)))
            env.close()
            return records

    ref, fast = run("numpy"), run("numba")
    np.testing.assert_array_equal(ref[0][0], fast[0][0])
    for a, b in zip(ref[1:], fast[1:], strict=True):
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        info_a, info_b = a[4], b[4]
        assert sorted(info_a) == sorted(info_b)
        for key in info_a:
            if key == "final_info":
                assert sorted(info_a[key]) == sorted(info_b[key])
                for sub in info_a[key]:
                    assert_close(info_a[key][sub], info_b[key][sub], ATOL, sub)
            elif key == "final_obs":  # an object array: the ended sub-envs' last observations, None elsewhere
                for u, v in zip(info_a[key], info_b[key], strict=True):
                    assert (u is None) == (v is None)
                    if u is not None:
                        np.testing.assert_array_equal(u, v)
            else:
                assert_close(info_a[key], info_b[key], ATOL, key)
    assert any("final_obs" in r[4] for r in ref[1:])


# ----------------------------------------------------------------------------------------------------------
# Debuggable as plain Python
# ----------------------------------------------------------------------------------------------------------


def test_row_functions_run_as_plain_python_with_jit_disabled() -> None:
    """``NUMBA_DISABLE_JIT=1`` runs the very same row functions interpreted: the same episode to rounding."""
    code = (
        "import numpy as np, gymnasium as gym, redundant_avoid_env\n"
        "env = gym.make('RedundantAvoid-v0', action_mode='residual', n_obstacles=2, link_features=True,"
        " residual_gate='look_ahead', proximity_penalty=1.0)\n"
        "obs, _ = env.reset(seed=3)\n"
        "rows = [obs]\n"
        "for a in np.random.default_rng(0).uniform(-1, 1, (5, 6)):\n"
        "    obs, r, *_ = env.step(a)\n"
        "    rows.append(np.append(obs, r))\n"
        "print(repr(np.concatenate(rows).tolist()))\n"
    )
    root = Path(__file__).resolve().parents[2]
    results = []
    for disable in ("1", "0"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable, "PYTHONPATH": str(root)}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        results.append(np.array(eval(out.stdout)))  # noqa: S307  (our own subprocess's repr of a float list)
    np.testing.assert_allclose(results[0], results[1], atol=1e-6, rtol=0)
