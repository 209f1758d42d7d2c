"""Reliability fixes of issue 10, one test (or a few) per row D1-D15 (D9, model files, is tested with the policy
loader), each failing on the code before the fix: no silent NaN, the env working after any rejected reset, a time
limit that never lies, copies that continue, strict inputs and short messages."""

from __future__ import annotations

import copy
import json
import pickle
import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import redundant_avoid_env  # noqa: F401  (registers RedundantAvoid-v0)
from redundant_avoid_env import ControllerConfig, RedundantAvoidEnv, RedundantAvoidVectorEnv

ENV_ID = "RedundantAvoid-v0"
ZERO = np.zeros(6, dtype=np.float32)
BAD_Q0 = {"q0": [float("nan")] * 6}


def rollout(env: Any, actions: np.ndarray) -> list[np.ndarray]:
    out = []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        out.append(np.concatenate([obs.ravel(), np.atleast_1d(np.float32(reward))]))
        if np.any(terminated) or np.any(truncated):
            break
    return out


def generator_state(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state, sort_keys=True, default=str)


# -- D1: damping -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("damping", [1e-8, 1e-12, 1e-4, 1e154, 1e155])
def test_d1_damping_outside_its_range_is_refused(damping: float) -> None:
    with pytest.raises(ValueError, match=r"^damping must be 0 .*\[0\.001, 1000\.0\]"):
        ControllerConfig(damping=damping)
    with pytest.raises(ValueError, match="damping"):
        gym.make(ENV_ID, action_mode="residual", scenario="arm_blocked",
                 controller={"damping": damping, "checked_points": "every_link"})


@pytest.mark.parametrize("damping", [0.0, 1e-3, 1e3])
@pytest.mark.parametrize("controller", [{"checked_points": "every_link"}, {"avoid_task": "full"},
                                        {"avoid_task": "full", "checked_points": "every_link"}])
def test_d1_report_reproducer_stays_finite_at_the_range_ends(damping: float, controller: dict[str, Any]) -> None:
    env = gym.make(ENV_ID, action_mode="residual", scenario="arm_blocked", controller={"damping": damping,
                                                                                        **controller})
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(ZERO)
        assert np.all(np.isfinite(obs)) and np.isfinite(info["lambda"])
        if terminated or truncated:
            break


# -- D2, D3: rejected resets ---------------------------------------------------------------------------------
def test_d2_env_keeps_working_after_a_rejected_first_reset() -> None:
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=re.escape("options['q0']")):
        env.reset(options=BAD_Q0)
    env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(ZERO)
        assert obs in env.observation_space


@pytest.mark.parametrize("bad", [{"options": BAD_Q0}, {"options": {"scenario": "nowhere"}}, {"seed": -1},
                                 {"seed": "0"}, {"options": {"goal": [100.0, 0.0]}}, {"options": ["q0"]}])
def test_d3_rejected_reset_needs_a_reset_and_the_time_limit_never_lies(bad: dict[str, Any]) -> None:
    env = gym.make(ENV_ID, action_mode="residual")
    env.reset(seed=1, options={"scenario": "failure"})
    for _ in range(150):
        env.step(ZERO)
    with pytest.raises(ValueError):
        env.reset(**bad)
    with pytest.raises(gym.error.ResetNeeded, match="rejected reset"):
        env.step(ZERO)
    env.reset(seed=1, options={"scenario": "failure"})
    for step in range(1, 201):  # noqa: B007 - the count is checked after the loop
        _, _, terminated, truncated, _ = env.step(ZERO)
        assert not terminated
        if truncated:
            break
    assert step == 200


def test_d3_rejected_reset_leaves_the_episode_stream_as_it_was() -> None:
    plain, rejected = gym.make(ENV_ID), gym.make(ENV_ID)
    plain.reset(seed=3)
    rejected.reset(seed=3)
    with pytest.raises(ValueError):
        rejected.reset(seed=99, options=BAD_Q0)  # the seed is not applied either
    np.testing.assert_array_equal(plain.reset()[0], rejected.reset()[0])


# -- D4: copies ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("wrapped", [False, True])
def test_d4_copy_of_a_single_env_mid_episode_continues_identically(how: str, wrapped: bool) -> None:
    env = gym.make(ENV_ID, n_obstacles=2) if wrapped else RedundantAvoidEnv(n_obstacles=2)
    env.reset(seed=5)
    actions = np.random.default_rng(0).uniform(-1, 1, (260, 6)).astype(np.float32)
    rollout(env, actions[:40])
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    for a, b in zip(rollout(env, actions[40:]), rollout(clone, actions[40:]), strict=True):
        np.testing.assert_array_equal(a, b)
    # the RNG travelled too: the next episodes agree
    np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])


# -- D5, D12, D15: vector env validation ---------------------------------------------------------------------
def test_d5_vector_reset_rejected_for_one_row_touches_no_row() -> None:
    venv = RedundantAvoidVectorEnv(num_envs=4)
    venv.reset(seed=0)
    before = [generator_state(g) for g in venv.sub_env_generators]
    obs_before = venv.task.observe().copy()
    env_options = [None, None, BAD_Q0, None]
    with pytest.raises(ValueError, match=re.escape("options['env_options'][2]")):
        venv.reset(seed=[10, 11, 12, 13], options={"env_options": env_options})
    assert [generator_state(g) for g in venv.sub_env_generators] == before
    np.testing.assert_array_equal(venv.task.observe(), obs_before)


def test_d12_bad_action_rows_are_named_in_a_short_message() -> None:
    venv = RedundantAvoidVectorEnv(num_envs=1024)
    venv.reset(seed=0)
    actions = np.zeros((1024, 6))
    actions[700, 3] = np.nan
    with pytest.raises(ValueError) as caught:
        venv.step(actions)
    message = str(caught.value)
    assert "700" in message and len(message) < 200


def test_d15_options_are_validated_with_an_all_false_reset_mask() -> None:
    venv = RedundantAvoidVectorEnv(num_envs=3)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("options['q0']")):
        venv.reset(options={"reset_mask": np.zeros(3, dtype=bool), **BAD_Q0})
    with pytest.raises(ValueError, match=re.escape("options['env_options'][1]")):
        venv.reset(options={"reset_mask": np.zeros(3, dtype=bool), "env_options": [None, {"bogus": 1}, None]})


# -- D6, D7, D13: construction-time checks -------------------------------------------------------------------
def test_d6_named_scenario_on_another_arm_is_refused_at_construction() -> None:
    with pytest.raises(ValueError, match="link_lengths"):
        gym.make(ENV_ID, scenario="free", link_lengths=(3.0,) * 4)
    env = gym.make(ENV_ID, link_lengths=(3.0,) * 4)  # the random scenario is defined for any arm
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("options['scenario']='free'")):
        env.reset(options={"scenario": "free"})


def test_d7_arm_too_short_for_the_random_protocol_is_refused_at_construction() -> None:
    with pytest.raises(ValueError, match="link_lengths"):
        RedundantAvoidEnv(link_lengths=(0.3, 0.3))
    env = RedundantAvoidEnv(link_lengths=(0.3, 0.3), scenario="random_report")
    env.reset(seed=0, options={"q0": [0.0, 0.0], "goal": [0.3, 0.3], "centers": [[5.0, 5.0]]})


def test_d7_pinned_values_skip_sampling() -> None:
    env = RedundantAvoidEnv()
    env.reset(seed=0)
    state = generator_state(env.np_random)
    _, info = env.reset(options={"q0": np.zeros(6), "goal": [5.0, 5.0], "centers": [[-5.0, 0.0]]})
    assert info["infeasible_draws"] == 0
    assert generator_state(env.np_random) == state


@pytest.mark.parametrize("lengths", [(1e77,) * 6, (2.0, 2.0, 1e4), (1e-4, 2.0)])
def test_d13_link_lengths_outside_their_range_are_refused(lengths: tuple[float, ...]) -> None:
    with pytest.raises(ValueError, match=r"link_lengths must each be in \[0\.001, 1000\.0\]"):
        RedundantAvoidEnv(link_lengths=lengths, scenario="random_report")


# -- D8: obstacles outside their bounce box ------------------------------------------------------------------
def test_d8_moving_obstacle_outside_the_box_is_refused_at_reset() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("options['centers']") + ".*workspace_half_width"):
        env.reset(options={"centers": [[100.0, 0.0]], "velocities": [[0.5, 0.0]]})
    env.reset(options={"centers": [[100.0, 0.0]]})  # static: stays where it is put (out of reach)
    with pytest.raises(ValueError, match=re.escape("options['velocities']")):
        env.reset(options={"scenario": "free", "velocities": [[0.1, 0.0]]})  # free's obstacle is at (20, 20)


@pytest.mark.parametrize("half_width", [9.0, 10.4])
def test_d8_workspace_smaller_than_the_sampling_square_is_refused_for_moving_obstacles(half_width: float) -> None:
    with pytest.raises(ValueError, match=r"^workspace_half_width must be >= 10 \+ obstacle_radius = 10\.5"):
        RedundantAvoidEnv(workspace_half_width=half_width)
    RedundantAvoidEnv(workspace_half_width=half_width, obstacle_speed_range=(0.0, 0.0))  # static: fine


def test_d8_accepted_moving_obstacles_move_continuously() -> None:
    env = RedundantAvoidEnv(n_obstacles=3, workspace_half_width=10.5, obstacle_speed_range=(0.5, 1.0))
    for seed in range(20):
        env.reset(seed=seed)
        previous = env.task.centers[0].copy()
        for _ in range(60):
            env.step(ZERO)
            step = np.abs(env.task.centers[0] - previous)
            assert np.all(step <= 1.0 + 1e-12), step
            previous = env.task.centers[0].copy()


# -- D10: non-real-number inputs -----------------------------------------------------------------------------
@pytest.mark.parametrize("q0", [["0"] * 6, [True] * 6, [1j] * 6, [None] * 6, [True] + [0.0] * 5,
                                [np.float64(0.0)] * 5 + [np.bool_(False)]])
def test_d10_non_real_q0_is_refused(q0: list[Any]) -> None:
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=re.escape("options['q0']")):
        env.reset(options={"q0": q0})


@pytest.mark.parametrize("action", [["0.5"] * 6, [True] * 6, [0.5 + 1j] * 6, np.array([1] * 6, dtype=complex)])
def test_d10_non_real_actions_are_refused_on_every_surface(action: Any) -> None:
    from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    venv = RedundantAvoidVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        venv.step([action, action])
    sb3 = RedundantAvoidSB3VecEnv(num_envs=2)
    sb3.reset()
    with pytest.raises(ValueError, match="action"):
        sb3.step(np.array([action, action]))


@pytest.mark.parametrize(("name", "value"), [("residual_scale", "0.5"), ("residual_scale", True),
                                             ("obstacle_radius", "0.5"), ("goal_tolerance", 0.1 + 0j),
                                             ("obstacle_speed_range", ("0.1", 0.2)),
                                             ("obstacle_speed_range", (False, True))])
def test_d10_non_real_constructor_numbers_are_refused(name: str, value: Any) -> None:
    with pytest.raises(ValueError, match=re.escape(name)):
        RedundantAvoidEnv(**{name: value})


@pytest.mark.parametrize(("name", "value"), [("damping", "0.05"), ("alpha", True), ("ee_speed", 0.5j),
                                             ("unilateral", "no"), ("obstacle_feedforward", 1)])
def test_d10_non_real_controller_settings_are_refused(name: str, value: Any) -> None:
    with pytest.raises(ValueError, match=f"^{name} "):
        ControllerConfig(**{name: value})


# -- D11: SB3 adapter ------------------------------------------------------------------------------------------
def test_d11_sb3_step_none_is_a_value_error_and_leaves_the_env_usable() -> None:
    from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv

    sb3 = RedundantAvoidSB3VecEnv(num_envs=2)
    sb3.reset()
    with pytest.raises(ValueError, match="actions"):
        sb3.step(None)
    with pytest.raises(ValueError, match="step_async"):
        sb3.step_wait()
    obs, *_ = sb3.step(np.zeros((2, 6)))
    assert obs.shape == (2, sb3.observation_space.shape[0])


# -- D14: bounded render trail -------------------------------------------------------------------------------
def test_d14_render_trail_is_bounded_without_a_time_limit() -> None:
    from redundant_avoid_env.rendering import TRAIL_POINTS

    env = RedundantAvoidEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3 * TRAIL_POINTS):
        env.step(ZERO)
    assert len(env._trail) == TRAIL_POINTS
    np.testing.assert_array_equal(env._trail[-1], env.task.positions[0, -1])
    assert env.render().shape == (600, 600, 3)
    venv = RedundantAvoidVectorEnv(num_envs=1, max_episode_steps=10_000, render_mode="rgb_array")
    venv.reset(seed=0)
    for _ in range(2 * TRAIL_POINTS):
        venv.step(np.zeros((1, 6)))
    assert len(venv._trails[0]) == TRAIL_POINTS


# -- min_clearance +inf and strict JSON ------------------------------------------------------------------------
def test_min_clearance_is_inf_without_obstacles_and_json_safe_writes_strict_json() -> None:
    from redundant_avoid_env.validation import dumps_json, json_safe

    env = gym.make(ENV_ID, n_obstacles=0)
    _, reset_info = env.reset(seed=0)
    _, _, _, _, info = env.step(ZERO)
    assert reset_info["min_clearance"] == np.inf and info["min_clearance"] == np.inf
    record = {"min_clearance": info["min_clearance"], "nan": np.float32("nan"), "array": np.array([1.0, -np.inf]),
              "tuple": (np.int64(3), np.bool_(True)), 7: "key"}
    text = dumps_json(record)

    def refuse(constant: str) -> None:
        raise AssertionError(f"non-strict JSON constant {constant}")

    assert json.loads(text, parse_constant=refuse) == {"min_clearance": None, "nan": None, "array": [1.0, None],
                                                       "tuple": [3, True], "7": "key"}
    assert json_safe([np.float64(2.5)]) == [2.5] and type(json_safe(np.float32(1.5))) is float


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_d4_copies_after_rendering_continue_too(how: str) -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array")
    venv = RedundantAvoidVectorEnv(num_envs=2, render_mode="rgb_array")
    env.reset(seed=0)
    venv.reset(seed=0)
    env.render()
    venv.render()
    for original in (env, venv):
        clone = copy.deepcopy(original) if how == "deepcopy" else pickle.loads(pickle.dumps(original))
        action = np.zeros(original.action_space.shape, np.float32)
        np.testing.assert_array_equal(original.step(action)[0], clone.step(action)[0])
        np.testing.assert_array_equal(original.render(), clone.render())
        clone.close()


def test_fuzz_script_runs_its_checks_and_prints_counts(capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "fuzz.py"
    spec = importlib.util.spec_from_file_location("fuzz_script", path)
    assert spec is not None and spec.loader is not None
    fuzz = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fuzz)
    assert fuzz.main(["--steps", "3000", "--seed", "3", "--num-envs", "4", "--steps-per-config", "800"]) == 0
    out = capsys.readouterr().out
    counts = {line.split()[0]: int(line.split()[1]) for line in out.splitlines()[1:] if len(line.split()) == 2}
    assert counts["failures"] == 0 and counts["vector_steps"] + counts["single_steps"] >= 3000
    assert counts["resets_rejected"] > 0 and counts["invalid_actions_rejected"] > 0


def test_fuzzer_valid_options_are_accepted_by_the_env() -> None:
    """The fuzzer's "valid" reset options must be valid: crowded (level 2) is never drawn for fewer than
    CROWDED_MIN_OBSTACLES slots, which the env refuses (a false fuzz failure with --steps 20000 --seed 3 before)."""
    from redundant_avoid_env.fuzzing import valid_options
    from redundant_avoid_env.scenarios import CROWDED_MIN_OBSTACLES
    from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

    rng = np.random.default_rng(0)
    drawn = {k: {valid_options(rng, k).get("scenario") for _ in range(600)} for k in (1, 2, CROWDED_MIN_OBSTACLES)}
    assert "crowded" not in drawn[1] | drawn[2] and "crowded" in drawn[CROWDED_MIN_OBSTACLES]
    env = RedundantAvoidVectorEnv(num_envs=1, n_obstacles=2)
    for _ in range(40):  # each is accepted (no ValueError)
        env.reset(seed=1, options=valid_options(rng, 2))
    env.close()
