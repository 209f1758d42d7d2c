"""The registered difficulty levels, the level-2 (``crowded``) sampler and ``evaluate(..., env_id=...)``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env
from agents.cli import evaluate_main
from agents.evaluation.harness import evaluate
from redundant_avoid_env import LEVEL_IDS, LEVELS, PlanarArm
from redundant_avoid_env.arm import joint_positions_batch
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.scenarios import (
    CROWDED_SPEED_RANGE,
    CROWDED_START_CLEARANCE,
    TrapSampling,
    crowded_sampling,
    sample_crowded_instance,
)


def test_levels_registered_with_steps_thresholds_and_kwargs() -> None:
    assert LEVEL_IDS == ("RedundantAvoid-v0", "RedundantAvoidLevel1-v0", "RedundantAvoidLevel2-v0",
                         "RedundantAvoidLevel3-v0")
    assert [LEVELS[i].level for i in LEVEL_IDS] == [0, 1, 2, 3]
    for env_id, level in LEVELS.items():
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == level.max_episode_steps == 200
        assert spec.reward_threshold == level.reward_threshold
        assert spec.kwargs == level.kwargs
        assert spec.entry_point == "redundant_avoid_env.env:RedundantAvoidEnv"
    assert gym.spec("RedundantAvoid-v0").kwargs == {}  # level 0 unchanged
    assert gym.spec("RedundantAvoid-v0").reward_threshold == redundant_avoid_env.REWARD_THRESHOLD == 18.0
    # Harder levels: the baseline's mean return (the threshold) is lower than on level 0.
    assert LEVELS["RedundantAvoidLevel1-v0"].reward_threshold < 18.0
    assert LEVELS["RedundantAvoidLevel2-v0"].reward_threshold < 18.0
    assert LEVELS["RedundantAvoidLevel3-v0"].reward_threshold < LEVELS["RedundantAvoidLevel2-v0"].reward_threshold
    assert LEVELS["RedundantAvoidLevel1-v0"].kwargs == {"scenario": "trap"}
    level2 = LEVELS["RedundantAvoidLevel2-v0"].kwargs
    assert level2["scenario"] == "crowded" and level2["n_obstacles"] >= 3
    assert tuple(level2["obstacle_speed_range"]) == (0.05, 0.3)


@pytest.mark.parametrize("env_id", LEVEL_IDS)
def test_each_level_makes_resets_and_steps(env_id: str) -> None:
    env = gym.make(env_id)
    observation, _ = env.reset(seed=3)
    assert env.observation_space.contains(observation)
    _, _, _, truncated, _ = env.step(env.action_space.sample())
    assert env.spec.max_episode_steps == 200 and not truncated
    config = env.unwrapped.config
    assert config.scenario == LEVELS[env_id].kwargs.get("scenario", "random")
    env.close()


def _distance_to_segment(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    t = np.clip(np.dot(point - a, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(point - a - t * d))


def _in_the_way(center: np.ndarray, q0: np.ndarray, goal: np.ndarray, arm: PlanarArm, lateral: float) -> bool:
    """Within ``lateral`` of one of the trap rules' lines at the start."""
    positions = joint_positions_batch(q0[None], arm.link_lengths)[0]
    axis = goal / np.linalg.norm(goal)
    middle = positions[arm.n_joints // 2]
    lines = [(np.zeros(2), goal), (positions[-1], goal), (middle, axis * float(np.dot(middle, axis)))]
    return min(_distance_to_segment(center, a, b) for a, b in lines) <= lateral + 1e-9


def test_crowded_sampler_properties() -> None:
    arm = PlanarArm()
    rng = np.random.default_rng(11)
    sampling = crowded_sampling()
    speeds = []
    for _ in range(60):
        instance, rejected = sample_crowded_instance(rng, arm, sampling)
        assert rejected >= 0
        assert instance.n_obstacles >= 3
        speed = np.linalg.norm(instance.velocities, axis=-1)
        assert np.all(speed >= CROWDED_SPEED_RANGE[0] - 1e-12) and np.all(speed <= CROWDED_SPEED_RANGE[1] + 1e-12)
        speeds.extend(speed)
        # Every obstacle is placed in the way (at least one is the level's definition).
        for center in instance.centers:
            assert _in_the_way(center, instance.q0, instance.goal, arm, sampling.lateral_offset)
        # Filtered: goal reachable, the start clear by the crowded margin.
        assert 4.0 - 1e-9 <= np.linalg.norm(instance.goal) <= 10.5 + 1e-9
        positions = joint_positions_batch(instance.q0[None], arm.link_lengths)
        from redundant_avoid_env.arm import clearances_batch

        clear = clearances_batch(positions, instance.centers[None], instance.radii[None])
        assert np.min(clear) >= CROWDED_START_CLEARANCE - 1e-9
    assert max(speeds) > 0.25 and min(speeds) < 0.1  # the whole speed range is used


def test_crowded_sampler_is_seeded_and_validates_before_drawing() -> None:
    arm = PlanarArm()
    a, _ = sample_crowded_instance(np.random.default_rng(5), arm)
    b, _ = sample_crowded_instance(np.random.default_rng(5), arm)
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    with pytest.raises(ValueError, match="n_obstacles must be >= 3"):
        sample_crowded_instance(rng, arm, TrapSampling(n_obstacles=2, speed_range=(0.05, 0.3)))
    with pytest.raises(ValueError, match="speed_range"):
        sample_crowded_instance(rng, arm, TrapSampling(n_obstacles=3))
    assert rng.bit_generator.state == state
    with pytest.raises(ValueError, match="n_obstacles must be >= 3 for scenario 'crowded'"):
        EnvConfig(scenario="crowded", n_obstacles=2)
    env = gym.make("RedundantAvoidLevel2-v0", n_obstacles=5)  # more obstacles: allowed
    env.reset(seed=0)
    assert env.unwrapped.config.n_obstacles == 5
    env.close()


@pytest.mark.parametrize("seed", [2, 9])
def test_level2_env_obstacles_move_and_bounce(seed: int) -> None:
    env = gym.make("RedundantAvoidLevel2-v0", terminate_on_collision=False)
    env.reset(seed=seed)
    task, config = env.unwrapped.task, env.unwrapped.config
    assert config.base_keepout == LEVELS["RedundantAvoidLevel2-v0"].kwargs["base_keepout"] > 1.0
    start = task.centers.copy()
    radii = task.radii.copy()
    # The keep-out disc around the base: radius + base_keepout, or the start distance if the obstacle began closer.
    keepout = np.minimum(radii + config.base_keepout, np.linalg.norm(start, axis=-1))
    headings = []
    for _ in range(200):
        env.step(np.zeros(6, dtype=np.float32))
        centers = task.centers
        assert np.all(np.abs(centers) <= config.workspace_half_width + 1e-9)
        assert np.all(np.linalg.norm(centers, axis=-1) >= keepout - 1e-6)
        headings.append(task.velocities.copy())
    assert np.all(np.linalg.norm(task.centers - start, axis=-1) > 0)
    speeds = np.linalg.norm(np.array(headings), axis=-1)
    np.testing.assert_allclose(speeds, speeds[:1].repeat(len(speeds), 0))  # a bounce keeps the speed
    turned = np.any(np.abs(np.diff(np.array(headings), axis=0)) > 1e-9)
    assert turned  # at least one obstacle bounced (off a wall or the base's disc)
    env.close()


def test_evaluate_env_id_runs_the_levels_episodes() -> None:
    # Level 1 is the trap protocol; level 0 the default env (strict protocol, moving obstacles): the same episodes.
    level1 = evaluate("baseline", 12, 7, env_id="RedundantAvoidLevel1-v0", n_envs=4)
    trap = evaluate("baseline", 12, 7, scenario="trap", n_envs=4)
    np.testing.assert_array_equal(level1.results["RedundantAvoidLevel1-v0"].min_clearance,
                                  trap.results["trap"].min_clearance)
    level0 = evaluate("baseline", 12, 7, env_id="RedundantAvoid-v0", n_envs=4)
    strict = evaluate("baseline", 12, 7, protocol="strict", moving=True, engine="env", n_envs=4)
    np.testing.assert_array_equal(level0.results["RedundantAvoid-v0"].min_clearance,
                                  strict.results["random"].min_clearance)
    level2 = evaluate("look_ahead_filter", 8, 7, env_id="RedundantAvoidLevel2-v0", n_envs=4)
    assert level2.record["config"]["env_id"] == "RedundantAvoidLevel2-v0"
    assert level2.record["config"]["sampling"]["n_obstacles"] == LEVELS["RedundantAvoidLevel2-v0"].kwargs["n_obstacles"]
    assert "success_rate_ci95" in level2.record


def test_evaluate_env_id_refusals() -> None:
    with pytest.raises(ValueError, match="env_id must be one of"):
        evaluate("baseline", 4, env_id="CartPole-v1")
    with pytest.raises(ValueError, match="env_id"):
        evaluate("baseline", 4, env_id="RedundantAvoidLevel1-v0", scenario="trap")
    with pytest.raises(ValueError, match="fixed by"):
        evaluate("baseline", 4, env_id="RedundantAvoidLevel2-v0", n_obstacles=1)


def test_cli_env_id(tmp_path, capsys) -> None:
    out = tmp_path / "r.json"
    assert evaluate_main(["--env-id", "RedundantAvoidLevel2-v0", "--episodes", "4", "--n-envs", "2",
                          "--json", str(out)]) == 0
    assert "RedundantAvoidLevel2-v0" in capsys.readouterr().out
    assert '"env_id": "RedundantAvoidLevel2-v0"' in out.read_text()
    with pytest.raises(SystemExit):
        evaluate_main(["--env-id", "RedundantAvoidLevel1-v0", "--scenario", "trap", "--episodes", "4"])
    with pytest.raises(SystemExit):
        evaluate_main(["--env-id", "NoSuchLevel-v0"])


def test_comparison_figure_panels(tmp_path) -> None:
    import matplotlib.image as mpimg

    from agents.evaluation.reports import bar_chart, rate_intervals

    def record(success: int, collided: int, n: int = 1000) -> dict:
        table = {"success": success, "collision_and_not_reached": collided, "collision_and_reached": 0}
        r = {"episodes": n, "table": table, "success_rate": success / n, "collision_rate": collided / n}
        return {**r, **rate_intervals(r)}

    close = {"a": record(992, 8), "b": record(997, 3), "c": record(13, 235)}
    far = {"a": record(700, 300), "b": record(900, 100)}
    bar_chart(close, tmp_path / "close.png", "close leaders")
    bar_chart(far, tmp_path / "far.png", "far apart")
    wide, narrow = mpimg.imread(tmp_path / "close.png"), mpimg.imread(tmp_path / "far.png")
    # Close leaders far above another policy get a third, zoomed panel; otherwise two panels.
    assert wide.shape[1] > 1.4 * narrow.shape[1]


def test_every_policy_of_a_figure_has_its_own_colour() -> None:
    from agents.evaluation.reports import policy_colours

    for n in (1, 5, 10, 11, 20, 22, 28, 60):
        colours = policy_colours(n)
        assert colours.shape == (n, 4)
        assert len({tuple(c) for c in colours}) == n  # the leaderboard's level-1 figure: 22 policies


def test_leaderboard_script_cells(tmp_path) -> None:
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "leaderboard.py"
    spec = importlib.util.spec_from_file_location("leaderboard", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "lb.json"
    assert module.main(["--episodes", "4", "--n-envs", "2", "--workers", "1", "--levels", "RedundantAvoidLevel1-v0",
                        "RedundantAvoidLevel2-v0", "--policies", "baseline", "models/residual_ppo",
                        "--json", str(out)]) == 0
    cells = json.loads(out.read_text())
    assert [(c["env_id"], c["policy"]) for c in cells] == [
        ("RedundantAvoidLevel1-v0", "baseline"), ("RedundantAvoidLevel1-v0", "models/residual_ppo"),
        ("RedundantAvoidLevel2-v0", "baseline"), ("RedundantAvoidLevel2-v0", "models/residual_ppo")]
    assert cells[0]["record"]["episodes"] == 4 and cells[1]["policy_seconds_per_step"] > 0
    assert "error" in cells[3]  # a level-0 model cannot read level 2's four obstacle slots
    from agents.evaluation.leaderboard import table

    text = table(cells)
    assert "| 1 | baseline |" in text and "n/a" in text


def test_crowded_reset_option_on_too_few_obstacles_is_rejected_early() -> None:
    """Found by the reliability state machine: a per-episode 'crowded' on a 1-obstacle env failed inside the
    sampler; it is now an early ValueError naming the option, and the episode goes on after a valid reset."""
    env = gym.make("RedundantAvoid-v0", n_obstacles=1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"options\['scenario'\]='crowded' needs n_obstacles >= 3"):
        env.reset(options={"scenario": "crowded"})
    env.reset(seed=1)
    env.step(np.zeros(6, np.float32))
