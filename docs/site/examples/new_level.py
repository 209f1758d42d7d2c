"""A new scenario and a new level over it: a scenario is an object with a ``sample`` method and one
``register_scenario`` line; a level is a :class:`~redundant_avoid_env.levels.Level` derived from an existing one
and one ``register_levels`` line. Here: the goal straight behind one static obstacle ("behind_the_obstacle").

Run: ``python docs/site/examples/new_level.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import redundant_avoid_env  # noqa: F401  (registers the package's scenarios and levels)
from redundant_avoid_env.levels import LEVELS, register_levels
from redundant_avoid_env.scenarios import Instance, SampledScenario, register_scenario, scenario_names


@dataclass(frozen=True)
class BehindTheObstacle(SampledScenario):
    """Random start; the goal at 5-9 from the base; the first obstacle on the base-goal line, halfway."""

    def sample(self, rng: np.random.Generator, settings, pins) -> tuple[Instance, int]:
        q0 = rng.uniform(-np.pi, np.pi, settings.arm.n_joints)
        angle, distance = rng.uniform(-np.pi, np.pi), rng.uniform(5.0, 9.0)
        goal = distance * np.array([np.cos(angle), np.sin(angle)])
        k = settings.n_obstacles
        centers = np.full((k, 2), 30.0)  # unused slots far outside the workspace
        centers[0] = goal / 2
        radii = np.full(k, settings.obstacle_radius)
        return Instance(q0, goal, centers, np.zeros((k, 2)), radii, name=self.name), 0


if "behind_the_obstacle" not in scenario_names():
    register_scenario(BehindTheObstacle("behind_the_obstacle", "the goal behind one static obstacle"))
LEVEL = LEVELS["RedundantAvoidLevel1-v0"].derive("BehindTheObstacle-v0", 1, reward_threshold=0.0,
                                                  scenario="behind_the_obstacle", obstacle_radius=1.0)
register_levels(LEVEL)


def main() -> None:
    env = gym.make("BehindTheObstacle-v0", action_mode="residual")
    obs, info = env.reset(seed=0)
    centers = env.unwrapped.observation_layout.obstacles(obs).centers
    assert env.spec.max_episode_steps == 200 and obs.shape == env.observation_space.shape
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))  # the controller
        if terminated or truncated:
            break
    print(f"first obstacle at {centers[0].round(2)}; controller: success={info['is_success']}, "
          f"collided={info['collided']}")
    again, _ = gym.make("BehindTheObstacle-v0", action_mode="residual").reset(seed=0)
    assert np.array_equal(again, env.reset(seed=0)[0])  # same seed, same episode


if __name__ == "__main__":
    main()
