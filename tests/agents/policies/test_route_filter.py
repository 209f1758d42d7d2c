"""Test-time filtering of the route chooser (agents/policies/route_filter.py): its settings, the check (a held
option is one whose committed rollout works, and it then works in the episode), the fallback, the episode hook."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from agents.evaluation.harness import evaluate
from agents.policies.env_wrappers import check_env_wrapper
from agents.policies.model_files import load_mlp_policy
from agents.policies.registry import resolve_policy
from agents.policies.route_choice import ViaPoints
from agents.policies.route_filter import FALLBACK, UNCHECKED, FilteredRouteChoicePolicy
from agents.training.route_choice import filtered_route_choice_model, level_config
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

MODELS = Path(__file__).resolve().parents[3] / "models"
NETWORK = MODELS / "level1_route_choice"
LEVEL1 = "RedundantAvoidLevel1-v0"


@pytest.mark.parametrize("values, message", [
    ({"filter_top_k": -1}, "filter_top_k"), ({"filter_top_k": 12}, r"filter_top_k must be an integer in \[0, 11\]"),
    ({"filter_top_k": True}, "filter_top_k"), ({"filter_top_k": 1.5}, "filter_top_k"),
    ({"filter_top_k": 2, "filter_fallback": "shield"}, "filter_fallback"),
])
def test_bad_filter_settings_are_refused(values: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ViaPoints.from_dict(values)


def test_filter_settings_round_trip_and_stay_out_of_unfiltered_files() -> None:
    settings = ViaPoints(filter_top_k=3, filter_fallback="stop")
    assert ViaPoints.from_dict(settings.to_dict()) == settings
    assert "filter_top_k" not in ViaPoints().to_dict()  # the folders written before filtering read as before


def test_the_filter_acts_without_the_shield_and_in_joint_velocity_mode() -> None:
    with pytest.raises(ValueError, match="without the shield"):
        check_env_wrapper({"route_choice": {"filter_top_k": 2}, "shield": {"inner_output": "command"}})
    scores = load_mlp_policy(NETWORK)
    with pytest.raises(ValueError, match="joint_velocity"):
        FilteredRouteChoicePolicy(level_config(LEVEL1, action_mode="residual"), scores, ViaPoints(filter_top_k=2))
    with pytest.raises(ValueError, match="filter_top_k >= 1"):
        FilteredRouteChoicePolicy(level_config(LEVEL1), scores, ViaPoints())


def _episodes(policy: FilteredRouteChoicePolicy, n_envs: int, seed: int, steps: int) -> list[tuple[int, bool, bool]]:
    """(held option, success, collided) of every episode that ends within ``steps`` steps of ``n_envs`` rows."""
    venv = RedundantAvoidVectorEnv(num_envs=n_envs, config=level_config(LEVEL1),
                                   autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = venv.reset(seed=seed)
    policy.episode_start(np.ones(n_envs, dtype=bool))
    out = []
    for _ in range(steps):
        action = policy(obs)
        held = policy.held.copy()
        obs, _, terminated, truncated, info = venv.step(action)
        done = terminated | truncated
        for i in np.flatnonzero(done):
            out.append((int(held[i]), bool(info["final_info"]["is_success"][i]),
                        bool(info["final_info"]["collided"][i])))
        if done.any():
            policy.episode_start(done)
    venv.close()
    return out


@pytest.fixture(scope="module")
def filtered_run() -> tuple[FilteredRouteChoicePolicy, list[tuple[int, bool, bool]]]:
    scores = load_mlp_policy(NETWORK)
    settings = ViaPoints.from_dict({**scores.config["env_wrapper"]["route_choice"], "filter_top_k": 3})
    policy = FilteredRouteChoicePolicy(level_config(LEVEL1), scores, settings)
    return policy, _episodes(policy, 30, 5000, 200)


def test_a_held_option_is_one_the_check_found_working_and_it_works_in_the_episode(filtered_run) -> None:
    """Level 1's obstacle is static, so the committed rollout from the observed start is the episode to come."""
    policy, episodes = filtered_run
    held = [e for e in episodes if e[0] >= 0]
    assert len(episodes) >= 30 and len(held) >= 25
    assert all(success and not collided for _, success, collided in held)
    assert policy.rollouts > len(episodes)  # some first choices were checked and rejected


def test_the_check_rejects_what_fails_and_the_stop_fallback_holds_still() -> None:
    """The controller's own route (option 0) ranked first, top 1, fallback stop: a start is held exactly when the
    controller alone solves it, and the others get a zero command (validation seed, 40 starts)."""
    config = level_config(LEVEL1)
    settings = ViaPoints(filter_top_k=1, filter_fallback="stop")
    first = np.eye(settings.n_options, dtype=np.float32)[0]
    policy = FilteredRouteChoicePolicy(config, lambda x: np.tile(first, (len(x), 1)), settings)
    venv = RedundantAvoidVectorEnv(num_envs=40, config=config)
    obs, _ = venv.reset(seed=5000)
    action = policy(obs)
    lost = policy.held == FALLBACK
    assert lost.any() and (~lost).any() and set(policy.held[~lost].tolist()) == {0}
    assert np.all(action[lost] == 0.0) and np.all(np.abs(action[~lost]).sum(axis=1) > 0)
    baseline = evaluate("baseline", 40, 5000, env_id=LEVEL1, n_envs=40).results[LEVEL1]  # episode i: row i
    np.testing.assert_array_equal(~lost, np.asarray(baseline.success, dtype=bool))


def _top2_policy() -> FilteredRouteChoicePolicy:
    """The shipped 11-option network filtered over its top 2, on level 1."""
    scores = load_mlp_policy(NETWORK)
    settings = ViaPoints.from_dict({**scores.config["env_wrapper"]["route_choice"], "filter_top_k": 2})
    return FilteredRouteChoicePolicy(level_config(LEVEL1), scores, settings)


def test_episode_start_checks_those_rows_again() -> None:
    policy = _top2_policy()
    venv = RedundantAvoidVectorEnv(num_envs=4, config=level_config(LEVEL1))
    obs, _ = venv.reset(seed=11)
    first = policy(obs)
    assert (policy.held != UNCHECKED).all() and policy.rollouts >= 4
    before = policy.rollouts
    policy(obs)
    assert policy.rollouts == before  # held: no new check
    policy.episode_start(np.array([False, True, False, False]))
    assert policy.held[1] == UNCHECKED and policy.elapsed[1] == 0 and policy.elapsed[0] == 2
    again = policy(obs)
    assert 1 <= policy.rollouts - before <= 2
    np.testing.assert_array_equal(again[1], first[1])  # the same start gives the same check and the same choice


@pytest.mark.parametrize("autoreset", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_a_caller_without_the_hook_gets_the_same_actions_new_episodes_found_by_their_jump(autoreset) -> None:
    # As the planner policy does: a row whose joints are not where its last action took them starts an episode.
    hooked, bare = _top2_policy(), _top2_policy()
    envs = [RedundantAvoidVectorEnv(num_envs=6, config=level_config(LEVEL1), autoreset_mode=autoreset,
                                    max_episode_steps=40) for _ in range(2)]
    obs = [env.reset(seed=21)[0] for env in envs]
    hooked.episode_start(np.ones(6, bool))
    done_prev = np.zeros(6, bool)
    episodes = 0
    for _ in range(130):
        a, b = hooked(obs[0]), bare(obs[1])
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(hooked.held, bare.held)
        steps = [env.step(x) for env, x in ((envs[0], a), (envs[1], b))]
        obs = [s[0] for s in steps]
        done = steps[0][2] | steps[0][3]
        episodes += int(done.sum())
        # The rows whose next observation is an episode's first: this step's (same step), the step after a done
        # (next step: that step ignores its action and resets).
        hooked.episode_start(done if autoreset == AutoresetMode.SAME_STEP else done_prev)
        done_prev = done
    assert episodes >= 12 and bare.checks == hooked.checks >= 6 + 12
    bare(obs[1])
    before = bare.rollouts
    bare(obs[1])  # the same observation asked again is not a new episode
    assert bare.rollouts == before


def test_a_joint_jump_with_the_same_goal_is_a_new_episode_and_the_action_s_own_motion_is_not() -> None:
    policy = _top2_policy()
    venv = RedundantAvoidVectorEnv(num_envs=3, config=level_config(LEVEL1))
    obs, _ = venv.reset(seed=5)
    layout = policy.network.layout
    action = policy(obs)
    checks = policy.checks
    obs, *_ = venv.step(action)  # where the action takes the joints: the same episode
    policy(obs)
    assert policy.checks == checks and policy.elapsed.tolist() == [2, 2, 2]
    moved = obs.copy()  # row 1 jumps (its goal and obstacles unchanged): a start the hook was not told about
    q = np.arctan2(moved[1, layout.slices["sin_q"]], moved[1, layout.slices["cos_q"]]) + 0.3
    moved[1, layout.slices["cos_q"]], moved[1, layout.slices["sin_q"]] = np.cos(q), np.sin(q)
    policy(moved)
    assert policy.checks == checks + 1 and policy.elapsed.tolist() == [3, 1, 3]


def test_the_model_folder_deploys_the_filter_by_name_and_is_reproducible(tmp_path: Path) -> None:
    folder = filtered_route_choice_model(NETWORK, tmp_path / "filtered", 3, "network", "test")
    config = load_mlp_policy(folder).config
    assert config["env_wrapper"] == {"route_choice": {**load_mlp_policy(NETWORK).config["env_wrapper"][
        "route_choice"], "filter_top_k": 3, "filter_fallback": "network"}}
    venv = RedundantAvoidVectorEnv(num_envs=2, config=level_config(LEVEL1))
    predict = resolve_policy(str(folder), 0).build(venv)
    assert callable(getattr(predict, "episode_start", None))
    one = evaluate(str(folder), 40, 5000, env_id=LEVEL1, n_envs=20)
    two = evaluate(str(folder), 40, 5000, env_id=LEVEL1, n_envs=20)
    for name in ("success", "collided", "steps_to_goal", "path_length"):
        np.testing.assert_array_equal(getattr(one.results[LEVEL1], name), getattr(two.results[LEVEL1], name))
    plain = evaluate(str(NETWORK), 40, 5000, env_id=LEVEL1, n_envs=20).record
    assert one.record["success_rate"] >= plain["success_rate"] and one.record["collision_rate"] <= 0.025
    with pytest.raises(ValueError, match="without a shield or a filter"):
        filtered_route_choice_model(folder, tmp_path / "twice", 3, "network", "test")


def _reference_works(venv: RedundantAvoidVectorEnv, settings: ViaPoints, choice: np.ndarray,
                     budget: np.ndarray) -> np.ndarray:
    """The compiled rollout's twin, one Python step at a time through the vector env (its info flags)."""
    from redundant_avoid_env.controller import NullSpaceController
    from redundant_avoid_env.route_geometry import route_command_batch

    config, task = venv.config, venv.task
    params = NullSpaceController(config.arm, config.controller_config).params
    ok, done = np.zeros(venv.num_envs, bool), budget <= 0
    for step in range(1, int(budget.max()) + 1):
        command = route_command_batch(task.positions, task.goal, task.positions[:, -1].copy(), task.centers,
                                      task.velocities, task.radii, task.active, choice,
                                      np.asarray(settings.margins), settings.directions, settings.switch_radius,
                                      params, float(config.max_joint_speed))[0]
        _, _, terminated, truncated, info = venv.step(command)
        ok |= ~done & np.asarray(info["is_success"], bool) & ~np.asarray(info["collided"], bool)
        done |= terminated | truncated | (step >= budget)
        if done.all():
            break
    return ok


@pytest.mark.parametrize("level, option", [(LEVEL1, 0), (LEVEL1, 2), (LEVEL1, 8), ("RedundantAvoidLevel3-v0", 2),
                                           ("RedundantAvoidLevel3-v0", 7)])
def test_the_compiled_rollout_is_the_step_by_step_one_and_leaves_the_task_as_it_was(level: str, option: int) -> None:
    # The rollout steps with the env's row functions, not its whole step pass: equal outcomes to the env's steps,
    # with static obstacles (level 1) and with drifters that bounce off the walls and the base (level 3).
    from redundant_avoid_env.route_geometry import route_rollouts

    settings = ViaPoints()
    config = level_config(level)
    compiled_env = RedundantAvoidVectorEnv(num_envs=24, config=config)
    compiled_env.reset(seed=77)
    task = compiled_env.task
    before = [np.array(a) for a in task.kernel_state()[2]]  # the state packs (copies)
    choice = np.full(24, option)
    budget = np.where(np.arange(24) % 4 == 0, 30, 200)  # some rows with too few steps to arrive
    params = compiled_env.config.controller_config
    from redundant_avoid_env.controller import NullSpaceController

    ok = route_rollouts(task, choice, budget, np.asarray(settings.margins), settings.directions,
                        settings.switch_radius, NullSpaceController(config.arm, params).params,
                        float(config.max_joint_speed))
    for a, b in zip(before, task.kernel_state()[2], strict=True):
        np.testing.assert_array_equal(a, b)
    stepped_env = RedundantAvoidVectorEnv(num_envs=24, config=config)
    stepped_env.reset(seed=77)
    np.testing.assert_array_equal(ok, _reference_works(stepped_env, settings, choice, budget))
    assert ok.any() and not ok.all()
    assert not ok[budget == 30].any() or ok[budget == 30].sum() < ok[budget == 200].sum()


def test_a_chooser_of_the_wrong_width_and_a_bad_rollout_option_are_refused_leaving_the_state() -> None:
    from redundant_avoid_env.controller import NullSpaceController
    from redundant_avoid_env.route_geometry import route_rollouts

    config = level_config(LEVEL1)
    settings = ViaPoints(filter_top_k=2)
    policy = FilteredRouteChoicePolicy(config, lambda x: np.zeros((len(x), settings.n_options + 1)), settings)
    venv = RedundantAvoidVectorEnv(num_envs=3, config=config)
    obs, _ = venv.reset(seed=1)
    with pytest.raises(ValueError, match=r"\(3, 11\) scores"):
        policy(obs)
    assert policy.checks == 0 and policy.rollouts == 0
    params = NullSpaceController(config.arm, config.controller_config).params
    for choice, budget in ((np.array([0, 11, 2]), np.full(3, 5)), (np.zeros(2, int), np.full(3, 5)),
                           (np.array([0, -1, 2]), np.full(3, 5))):
        with pytest.raises(ValueError, match="choice in 0..10"):
            route_rollouts(venv.task, choice, budget, np.asarray(settings.margins), settings.directions, 0.6, params,
                           float(config.max_joint_speed))
