"""The route-choosing network with the shield executing its choice (models/level1_route_choice_shielded): the
composition env_wrapper {"route_choice", "shield"} is checked, deployed in residual mode at full authority, and
acts as the shield over the network's own route command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.harness import evaluate
from agents.policies.env_wrappers import check_env_wrapper
from agents.policies.model_files import load_mlp_policy
from agents.policies.registry import resolve_policy
from agents.policies.route_choice import RouteChoicePolicy, ViaPoints
from agents.policies.shield import ShieldConfig, ShieldedPolicy
from agents.training.route_choice import level_config, shielded_route_choice_model
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

MODELS = Path(__file__).resolve().parents[3] / "models"
MODEL = MODELS / "level1_route_choice_shielded"
LEVEL1 = "RedundantAvoidLevel1-v0"


@pytest.mark.parametrize("spec, match", [
    ({"route_choice": {}, "shield": {"inner_output": "residual"}}, "inner_output"),
    ({"shield": {"inner_output": "command"}, "route_choice": {}}, "shield after it"),
    ({"route_choice": {}, "route": {}}, "shield after it"),
])
def test_only_the_shield_executing_the_command_composes_with_the_route_choice(spec: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        check_env_wrapper(spec)


def test_under_the_shield_the_chooser_must_read_goal_frame_inputs() -> None:
    config = level_config(LEVEL1, action_mode="residual", obstacle_side_features=True)
    with pytest.raises(ValueError, match="goal_frame"):
        RouteChoicePolicy(config, lambda x: x, ViaPoints(inputs="observation"))


@pytest.mark.parametrize(("network", "env_id"), [("level1_route_choice", LEVEL1),
                                                  ("level1_route_choice_small", LEVEL1),
                                                  ("level3_route_choice", "RedundantAvoidLevel3-v0")])
def test_the_shipped_folder_is_the_route_choice_network_under_the_shield(network: str, env_id: str) -> None:
    model = MODELS / f"{network}_shielded"
    shielded, plain = load_mlp_policy(model), load_mlp_policy(MODELS / network)
    assert shielded.config["env_id"] == plain.config["env_id"] == env_id
    for a, b in zip(shielded.weights + shielded.biases, plain.weights + plain.biases, strict=True):
        np.testing.assert_array_equal(a, b)
    wrapper = shielded.config["env_wrapper"]
    assert list(wrapper) == ["route_choice", "shield"] and wrapper["shield"]["inner_output"] == "command"
    resolved = resolve_policy(model)
    assert resolved.env_kwargs["action_mode"] == "residual" and resolved.env_kwargs["residual_scale"] == 2.0

    venv = RedundantAvoidVectorEnv(num_envs=6, config=level_config(env_id, **resolved.env_kwargs))
    obs, _ = venv.reset(seed=5000)
    predict = resolved.build(venv)
    inner = RouteChoicePolicy(venv, plain, ViaPoints.from_dict(wrapper["route_choice"]))
    by_hand = ShieldedPolicy(venv, inner, ShieldConfig.from_dict(wrapper["shield"]))
    for _ in range(30):
        action = predict(obs)
        np.testing.assert_array_equal(action, by_hand(obs))
        obs, *_ = venv.step(action)


def test_the_small_chooser_is_the_shipped_recipe_on_the_same_labels_with_a_smaller_network() -> None:
    small = load_mlp_policy(MODELS / "level1_route_choice_small")
    shipped = load_mlp_policy(MODELS / "level1_route_choice")
    assert small.hidden_sizes == [128, 128] and shipped.hidden_sizes == [256, 256]
    assert small.config["data"] == shipped.config["data"] and small.config["seed"] == shipped.config["seed"]
    assert small.config["env_wrapper"] == shipped.config["env_wrapper"]
    assert small.config["command"] == shipped.config["command"].replace(
        "models/level1_route_choice ", "models/level1_route_choice_small ") + " --hidden 128 128"
    shielded = load_mlp_policy(MODELS / "level1_route_choice_small_shielded").config["env_wrapper"]["shield"]
    assert shielded == load_mlp_policy(MODEL).config["env_wrapper"]["shield"]


def test_the_shield_removes_the_collisions_of_the_same_routes_on_seeded_episodes() -> None:
    """Validation seed, 60 episodes: the same network's routes, with and without the shield executing them (the
    controller's execution touches the obstacle in some of them; held out, 2000 episodes: 4.20 % -> 0.00 %)."""
    plain = evaluate(str(MODELS / "level1_route_choice"), 60, 5000, env_id=LEVEL1, n_envs=30).record
    shielded = evaluate(str(MODEL), 60, 5000, env_id=LEVEL1, n_envs=30).record
    assert plain["collision_rate"] > 0.0 and shielded["collision_rate"] == 0.0
    assert shielded["success_rate"] >= plain["success_rate"] - 0.05


def test_a_model_that_is_not_a_route_choice_one_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not a route_choice model"):
        shielded_route_choice_model(MODELS / "level0_ee_ppo", tmp_path / "x", {}, "test")


def test_on_level3_the_networks_route_choice_beats_the_shield_alone_on_seeded_episodes() -> None:
    """Validation seed, 200 episodes: the shield-executed level-3 network (deterministic, no sampling) against the
    shield driving the controller's own route (validation, 500 episodes: 64.4 % against 47.2 %; held out, 2000:
    62.65 % against 42.40 %)."""
    level3 = "RedundantAvoidLevel3-v0"
    routed = evaluate(str(MODELS / "level3_route_choice_shielded"), 200, 5000, env_id=level3, n_envs=50).record
    alone = evaluate("shield", 200, 5000, env_id=level3, n_envs=50).record
    assert routed["success_rate"] >= alone["success_rate"] + 0.08
    assert routed["collision_rate"] <= 0.03
