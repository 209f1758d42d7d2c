"""The shipped route-choosing network: deployed by path as its config.json composes it (network + controller)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agents.evaluation.harness import evaluate
from agents.policies.model_files import load_mlp_policy
from agents.policies.registry import resolve_policy
from agents.policies.route_choice import RouteChoicePolicy, ViaPoints, goal_frame_features
from agents.training.route_choice import level_config
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

MODEL = Path(__file__).resolve().parents[3] / "models" / "level1_route_choice"
LEVEL1 = "RedundantAvoidLevel1-v0"


def test_config_records_the_composition() -> None:
    config = json.loads((MODEL / "config.json").read_text())
    assert config["env_id"] == LEVEL1 and config["deterministic"] is True
    settings = ViaPoints.from_dict(config["env_wrapper"]["route_choice"])
    network = load_mlp_policy(MODEL)
    assert network.action_dim == settings.n_options and settings.inputs == "goal_frame"
    assert not list(MODEL.glob("*.zip")) and not list(MODEL.glob("*.pkl"))


def test_resolver_deploys_the_network_choosing_for_the_controller() -> None:
    resolved = resolve_policy(MODEL)
    assert resolved.env_kwargs == {"action_mode": "joint_velocity", "obstacle_side_features": True}
    venv = RedundantAvoidVectorEnv(num_envs=5, config=level_config(LEVEL1))
    obs, _ = venv.reset(seed=5000)
    predict = resolved.build(venv)
    assert isinstance(predict, RouteChoicePolicy)
    action = predict(obs)
    config = venv.config
    network = load_mlp_policy(MODEL)
    scores = network(goal_frame_features(config.observation_layout, np.asarray(config.link_lengths), obs)[0])
    np.testing.assert_array_equal(predict.last_choice, np.argmax(scores, axis=1))
    np.testing.assert_allclose(action, predict.command(obs, predict.last_choice))
    assert action.shape == (5, 6) and np.all(np.abs(action) <= 1.0)


def test_its_route_choice_beats_the_controllers_own_route_on_seeded_episodes() -> None:
    """On 40 seeded validation episodes (never the held-out seed) the network's routes reach the goal more often
    than the controller's own: the choice does the routing (held out, 2000 episodes: 89.6 % vs the baseline's
    ~64 %)."""
    chosen = evaluate(str(MODEL), 40, 5000, env_id=LEVEL1, n_envs=20)
    again = evaluate(str(MODEL), 40, 5000, env_id=LEVEL1, n_envs=20)
    own = evaluate("baseline", 40, 5000, env_id=LEVEL1, n_envs=20)
    assert chosen.record["success_rate"] == again.record["success_rate"]
    assert chosen.record["success_rate"] >= own.record["success_rate"] + 0.1
