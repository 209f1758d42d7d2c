"""Rollout-labelled option values, the collection loop, the fit, and the saved model deployed by path."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies.baseline import NullSpacePolicy
from agents.policies.registry import resolve_policy
from agents.policies.route_choice import RouteChoicePolicy, ViaPoints
from agents.training.route_choice import (
    FAILED,
    RouteChoiceLabeler,
    collect_route_choices,
    fit_route_choice,
    level_config,
    load_choice_data,
    save_route_choice_model,
)
from redundant_avoid_env.env import RedundantAvoidEnv

LEVEL1 = "RedundantAvoidLevel1-v0"
SETTINGS = ViaPoints((1.0, 3.0))


def _start_state(seed: int) -> dict[str, np.ndarray]:
    env = RedundantAvoidEnv(config=level_config(LEVEL1))
    env.reset(seed=seed)
    task = env.task
    return {"q": task.q.copy(), "goal": task.goal.copy(), "centers": task.centers.copy(),
            "velocities": task.velocities.copy(), "radii": task.radii.copy(), "elapsed": np.zeros(1, np.int64)}


def _baseline_outcome(seed: int) -> tuple[bool, int]:
    """The controller's own episode (option 0 is exactly it): success without collision, and its length."""
    env = RedundantAvoidEnv(config=level_config(LEVEL1))
    obs, _ = env.reset(seed=seed)
    policy = NullSpacePolicy(env)
    for step in range(1, 201):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            return bool(info["is_success"]) and not bool(info["collided"]), step
    return False, 200


def test_option_zero_value_is_the_controllers_own_episode() -> None:
    labeler = RouteChoiceLabeler(level_config(LEVEL1), SETTINGS)
    checked = 0
    for seed in range(6):
        values = labeler.values(_start_state(seed))
        assert values.shape == (1, SETTINGS.n_options)
        assert np.all((values == FAILED) | ((values > 0) & (values < 1)))
        success, steps = _baseline_outcome(seed)
        expected = 1.0 - steps / 200 if success else FAILED
        # The obstacle rows are float32 in the policy's observation, float64 here: the same episode to ~1e-5.
        assert values[0, 0] == pytest.approx(expected, abs=0.011)
        checked += success
    assert checked >= 2


def test_the_remaining_steps_bound_the_rollouts() -> None:
    labeler = RouteChoiceLabeler(level_config(LEVEL1), SETTINGS)
    state = _start_state(1)
    fresh = labeler.values(state)
    assert np.any(fresh > FAILED)
    late = labeler.values({**state, "elapsed": np.array([195])})
    assert np.all(late == FAILED)  # no route reaches the goal in 5 steps from the start


def test_collect_fit_save_and_deploy(tmp_path) -> None:
    data, record = collect_route_choices(LEVEL1, seed=3, n_envs=4, steps=30, label_every=10, settings=SETTINGS)
    assert len(data) == record["states"] > 0 and data.values.shape == (len(data), SETTINGS.n_options)
    assert data.observations.shape[1] == level_config(LEVEL1).observation_layout.size
    again, _ = collect_route_choices(LEVEL1, seed=3, n_envs=4, steps=30, label_every=10, settings=SETTINGS)
    np.testing.assert_array_equal(again.values, data.values)  # seeded: the same states and labels
    np.testing.assert_array_equal(again.observations, data.observations)
    data.save(tmp_path / "r0.npz", record)
    loaded = load_choice_data([tmp_path / "r0.npz"])
    np.testing.assert_array_equal(loaded.values, data.values)
    policy, fit = fit_route_choice(loaded, level_config(LEVEL1), SETTINGS, hidden=(16,), epochs=3)
    assert fit["mirrored"] and fit["states"] == 2 * len(loaded)  # each state and its mirror image
    assert policy.action_dim == SETTINGS.n_options and 0.0 <= fit["picks_working"] <= 1.0
    folder = save_route_choice_model(tmp_path / "model", policy, SETTINGS, LEVEL1, "test", {"fit": fit})
    resolved = resolve_policy(folder)
    assert resolved.env_kwargs["action_mode"] == "joint_velocity"
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    venv = RedundantAvoidVectorEnv(num_envs=3, config=level_config(LEVEL1))
    obs, _ = venv.reset(seed=0)
    predict = resolved.build(venv)
    assert isinstance(predict, RouteChoicePolicy)
    action = predict(obs)
    assert action.shape == (3, 6) and np.all(np.abs(action) <= 1)


def test_bad_arguments_and_foreign_files(tmp_path) -> None:
    with pytest.raises(ValueError, match="label_every"):
        collect_route_choices(LEVEL1, n_envs=2, steps=2, label_every=0)
    with pytest.raises(ValueError, match="beta"):
        collect_route_choices(LEVEL1, n_envs=2, steps=2, beta=1.5)
    with pytest.raises(ValueError, match="env_id"):
        level_config("RedundantAvoidLevel9-v0")
    np.savez(tmp_path / "other.npz", observations=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="not route-choice data"):
        load_choice_data([tmp_path / "other.npz"])


LEVEL3 = "RedundantAvoidLevel3-v0"


def test_the_shield_executor_applies_what_the_deployed_shield_applies() -> None:
    """The labeller's shield (``_Shielded``) gives the command :class:`ShieldedPolicy` applies in the deployed
    residual-mode env, from the same state and proposal."""
    from agents.policies.baseline import FULL_AUTHORITY_ENV_KWARGS
    from agents.policies.shield import ShieldConfig, ShieldedPolicy
    from agents.training.route_choice import _Shielded
    from redundant_avoid_env.config import EnvConfig
    from redundant_avoid_env.levels import LEVELS

    shield = ShieldConfig(margin=0.1, n_commands=16, inner_output="command")
    config = level_config(LEVEL3)
    executor = _Shielded(config, shield)
    deployed_env = RedundantAvoidEnv(config=EnvConfig(**{**LEVELS[LEVEL3].kwargs, **FULL_AUTHORITY_ENV_KWARGS}))
    deployed = ShieldedPolicy(deployed_env, config=shield)
    env = RedundantAvoidEnv(config=config)
    rng = np.random.default_rng(0)
    replaced = 0
    for seed in range(4):
        env.reset(seed=seed)
        for _ in range(25):
            task = env.task
            state = {"q0": task.q[0].copy(), "goal": task.goal[0].copy(), "centers": task.centers[0].copy(),
                     "velocities": task.velocities[0].copy(), "radii": task.radii[0].copy()}
            obs, _ = deployed_env.reset(seed=0, options=state)
            proposal = rng.uniform(-1.0, 1.0, (1, config.arm.n_joints))
            ours = executor(task, proposal)
            residual = deployed.shielded_action(obs[None], proposal)
            theirs = deployed_env.config.residual_scale * residual + deployed.layout.controller_command(obs[None])
            # float32 observations on the deployed side: the same command to float32 rounding
            np.testing.assert_allclose(ours, theirs, atol=2e-4)
            replaced += int(np.abs(ours - proposal).max() > 1e-6)
            _, _, terminated, truncated, _ = env.step(ours[0])
            if terminated or truncated:
                break
    assert replaced > 0  # random proposals near the obstacles: the shield did replace some


def test_shielded_labels_and_collection_record_the_shield() -> None:
    from agents.policies.shield import ShieldConfig

    shield = ShieldConfig(margin=0.1, n_commands=16, inner_output="command")
    config = level_config(LEVEL3)
    env = RedundantAvoidEnv(config=config)
    env.reset(seed=2)
    task = env.task
    state = {"q": task.q.copy(), "goal": task.goal.copy(), "centers": task.centers.copy(),
             "velocities": task.velocities.copy(), "radii": task.radii.copy(), "elapsed": np.zeros(1, np.int64)}
    plain = RouteChoiceLabeler(config, SETTINGS).values(state)
    shielded = RouteChoiceLabeler(config, SETTINGS, shield=shield).values(state)
    assert shielded.shape == plain.shape == (1, SETTINGS.n_options)
    assert np.all((shielded == FAILED) | ((shielded > 0) & (shielded < 1)))
    data, record = collect_route_choices(LEVEL3, seed=1, n_envs=3, steps=12, label_every=6, settings=SETTINGS,
                                         shield=shield)
    assert record["shield"] == shield.to_dict() and len(data) == record["states"] > 0


def _fixed_scores(option: int):
    """A chooser that always scores ``option`` highest."""
    def scores(inputs: np.ndarray) -> np.ndarray:
        out = np.zeros((inputs.shape[0], SETTINGS.n_options), dtype=np.float32)
        out[:, option] = 1.0
        return out
    return scores


def _held_then_continued(seed: int, option: int, hold: int, then: int) -> float:
    """The oracle of a continuation label, one episode in the single env: ``option`` for ``hold`` steps, then the
    chooser that always picks ``then``, each step commanded from the observation as the deployed chooser does."""
    env = RedundantAvoidEnv(config=level_config(LEVEL1))
    obs, _ = env.reset(seed=seed)
    policy = RouteChoicePolicy(env, _fixed_scores(then), SETTINGS)
    for step in range(1, 201):
        choice = np.array([option if step <= hold else then])
        obs, _, terminated, truncated, info = env.step(policy.command(obs[None], choice)[0])
        if terminated or truncated:
            return 1.0 - step / 200 if bool(info["is_success"]) and not bool(info["collided"]) else FAILED
    return FAILED


def test_continuation_labels_hold_the_option_then_follow_the_chooser() -> None:
    """With ``continuation``, option ``o``'s value is the episode that holds ``o`` for ``hold`` steps and then lets
    the chooser re-choose every step, checked against that episode run in the single env."""
    then, hold = 2, 6
    labeler = RouteChoiceLabeler(level_config(LEVEL1), SETTINGS, continuation=_fixed_scores(then), hold=hold)
    differs = reached = 0
    for seed in range(4):
        values = labeler.values(_start_state(seed))
        expected = [_held_then_continued(seed, option, hold, then) for option in range(SETTINGS.n_options)]
        np.testing.assert_allclose(values[0], expected, atol=0.011)
        committed = RouteChoiceLabeler(level_config(LEVEL1), SETTINGS).values(_start_state(seed))
        differs += int(not np.allclose(values, committed, atol=0.011))
        reached += int(np.count_nonzero(values > FAILED))
    assert differs > 0  # not the committed labels under another name
    assert reached >= 4  # some options reach the goal: the check compares arrival times, not only failures


def test_continuation_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="hold"):
        RouteChoiceLabeler(level_config(LEVEL1), SETTINGS, continuation=_fixed_scores(0), hold=0)
    with pytest.raises(ValueError, match="continuation"):
        RouteChoiceLabeler(level_config(LEVEL1), SETTINGS, continuation="models/x")
    data, record = collect_route_choices(LEVEL1, seed=3, n_envs=3, steps=12, label_every=6, settings=SETTINGS,
                                         continuation=_fixed_scores(1), hold=3)
    assert record["continuation"] and record["hold"] == 3 and len(data) == record["states"] > 0


def test_reliability_targets_rank_sure_options_first() -> None:
    from agents.training.route_choice import FAILED, reliability_targets

    values = np.array([[FAILED, 0.8, 0.3, 0.05], [0.6, FAILED, FAILED, 0.9]], dtype=np.float32)
    np.testing.assert_array_equal(reliability_targets(values, 1.0), values)  # the labels as they are
    targets = reliability_targets(values, 0.2)
    np.testing.assert_array_equal(targets == FAILED, values == FAILED)  # which options work is kept
    np.testing.assert_allclose(targets[0, 1:], [0.96, 0.86, 0.81], rtol=1e-6)
    assert np.all(np.argsort(targets[values > FAILED]) == np.argsort(values[values > FAILED]))  # speed order kept
    np.testing.assert_array_equal(reliability_targets(values, 0.0)[values > FAILED], 1.0)
    # The expected score of a doubtful fast option and a sure slow one: at w = 1 the fast one wins, at 0.2 the sure.
    def expected(p: float, v: float, w: float) -> float:
        return p * float(reliability_targets(np.array([[v]], np.float32), w)[0, 0]) + (1 - p) * FAILED
    assert expected(0.8, 0.8, 1.0) > expected(0.95, 0.3, 1.0)
    assert expected(0.8, 0.8, 0.2) < expected(0.95, 0.3, 0.2)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="speed_weight"):
            reliability_targets(values, bad)


def test_fit_with_a_speed_weight_records_it_and_checks_it_first() -> None:
    data, _ = collect_route_choices(LEVEL1, seed=3, n_envs=4, steps=20, label_every=10, settings=SETTINGS)
    _, fit = fit_route_choice(data, level_config(LEVEL1), SETTINGS, hidden=(8,), epochs=1, speed_weight=0.2)
    assert fit["speed_weight"] == 0.2
    _, plain = fit_route_choice(data, level_config(LEVEL1), SETTINGS, hidden=(8,), epochs=1)
    assert "speed_weight" not in plain
    with pytest.raises(ValueError, match="speed_weight"):
        fit_route_choice(data, level_config(LEVEL1), SETTINGS, hidden=(8,), epochs=1, speed_weight=2.0)


def test_failure_kind_sorts_a_failed_episode_by_its_first_wrong_step() -> None:
    from agents.training.route_choice import FAILED, FAILURE_KINDS, failure_kind

    F = FAILED
    assert failure_kind(np.array([0]), np.array([[F, F, F]])) == "start unsolvable"
    assert failure_kind(np.array([1, 0]), np.array([[F, F, 0.5], [0.4, F, F]])) == "first choice fails"
    assert failure_kind(np.array([2, 0, 1]), np.array([[F, F, 0.5], [0.4, F, F], [F, F, F]])) == (
        "dead state reached later")
    assert failure_kind(np.array([2, 1, 0]), np.array([[F, F, 0.5], [0.4, F, F], [F, F, F]])) == (
        "failing option chosen later")  # the first wrong step counts, not the dead end after it
    assert failure_kind(np.array([2, 0]), np.array([[F, F, 0.5], [0.4, F, F]])) == "no labelled wrong choice"
    assert set(FAILURE_KINDS) == {"start unsolvable", "first choice fails", "dead state reached later",
                                  "failing option chosen later", "no labelled wrong choice"}
    with pytest.raises(ValueError, match="one non-zero length"):
        failure_kind(np.array([0, 1]), np.array([[0.5, F]]))


def test_failure_breakdown_of_the_controllers_own_route_matches_its_episodes() -> None:
    """A chooser that always takes option 0 (the goal: the controller's own route) runs the controller's episodes,
    and option 0's committed value at a start *is* that episode: so it succeeds exactly where option 0 works from
    the start, and every failure is of the start (no option, or not option 0)."""
    from agents.training.route_choice import failure_breakdown

    def goal_first(x: np.ndarray) -> np.ndarray:
        scores = np.zeros((len(x), SETTINGS.n_options), dtype=np.float32)
        scores[:, 0] = 1.0
        return scores

    report = failure_breakdown(LEVEL1, goal_first, SETTINGS, n_episodes=12, seed=40, label_every=25)
    failures = report["failures"]
    failed = sum(sum(v.values()) for v in failures.values())
    assert failed == round((1 - report["success"]) * 12)
    assert failures["start unsolvable"]["timeout"] + failures["start unsolvable"]["collision"] + sum(
        failures["first choice fails"].values()) == failed
    np.testing.assert_allclose(report["first_choice_works"] * report["starts_solvable"], report["success"])
    with pytest.raises(ValueError, match="n_episodes"):
        failure_breakdown(LEVEL1, goal_first, SETTINGS, n_episodes=0)


def test_reflected_states_have_the_mirrored_labels() -> None:
    """The fit doubles its states with mirror images labelled by ``mirror_values``: right only if the committed
    rollouts themselves are mirror-symmetric. Reflect the states, label them afresh, compare."""
    from agents.training.route_choice import STATE_KEYS, RouteChoiceLabeler, mirror_states
    from redundant_avoid_env.arm import joint_positions_batch

    data, _ = collect_route_choices(LEVEL1, seed=11, n_envs=8, steps=40, label_every=20, settings=SETTINGS)
    states = {key: getattr(data, key) for key in STATE_KEYS}
    mirrored = mirror_states(states)
    np.testing.assert_allclose(mirrored["goal"], states["goal"], atol=1e-12)
    config = level_config(LEVEL1)
    arm, arm_mirrored = (joint_positions_batch(s["q"], np.asarray(config.link_lengths)) for s in (states, mirrored))
    assert not np.allclose(arm, arm_mirrored)
    np.testing.assert_allclose(mirror_states(mirrored)["q"], states["q"], atol=1e-12)  # an involution
    labels = RouteChoiceLabeler(config, SETTINGS).values(mirrored)
    np.testing.assert_allclose(labels, SETTINGS.mirror_values(data.values), atol=1e-6)
    assert not np.array_equal(labels, data.values)  # the sides do swap: the test can fail


def test_the_diagnose_command_runs_a_shipped_model_as_deployed() -> None:
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    script = [sys.executable, str(root / "scripts" / "route_choice.py"), "diagnose", "--episodes", "6",
              "--label-every", "50", "--workers", "1"]
    done = subprocess.run([*script, "--model", "models/level1_route_choice_shielded"], cwd=root,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["shield"]["margin"] == 0.1 and report["shield"]["n_commands"] == 16  # the model's own shield
    failed = sum(sum(kind.values()) for kind in report["failures"].values())
    assert failed == round(6 * (1 - report["success"])) and report["labelled_states"] >= 6
    bad = subprocess.run([*script, "--model", "models/level0_ee_ns_tqc_p30"], cwd=root, capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode == 2 and "not a route_choice model" in bad.stderr
