"""A new obstacle shape: a wall, built as a union of overlapping discs. The compiled kernels measure a link's
clearance to a disc (``redundant_avoid_env.kernels.geometry.link_obstacle_gap``); the clearance to a union is the
least clearance to its discs, so any shape that discs cover is an obstacle the env, the controller, the shield and
the planner already handle. Here a scenario pins a wall of five discs across the arm's way to its goal.

Run: ``python docs/site/examples/obstacle_shape.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import redundant_avoid_env  # noqa: F401
from redundant_avoid_env.scenarios import Instance, SampledScenario, register_scenario, scenario_names


def wall(start: np.ndarray, end: np.ndarray, radius: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` discs of ``radius`` centred along the segment ``start``-``end`` (they overlap when
    ``|end - start| / (count - 1) < 2 radius``)."""
    t = np.linspace(0.0, 1.0, count)[:, None]
    return start + t * (end - start), np.full(count, radius)


@dataclass(frozen=True)
class WallScenario(SampledScenario):
    """A wall of discs between the base and a goal on the far side of it."""

    def sample(self, rng: np.random.Generator, settings, pins) -> tuple[Instance, int]:
        k = settings.n_obstacles
        centers, radii = wall(np.array([-2.0, 5.0]), np.array([2.0, 5.0]), 0.6, k)
        goal = np.array([rng.uniform(-3.0, 3.0), 8.5])
        q0 = np.zeros(settings.arm.n_joints)
        q0[0] = rng.choice([-1.2, 1.2])  # start folded away from the wall, to one side
        return Instance(q0, goal, centers, np.zeros((k, 2)), radii, name=self.name), 0


if "wall" not in scenario_names():
    register_scenario(WallScenario("wall", "a wall of five overlapping discs", min_obstacles=5))


def main() -> None:
    centers, radii = wall(np.array([-2.0, 5.0]), np.array([2.0, 5.0]), 0.6, 5)
    assert np.all(np.linalg.norm(np.diff(centers, axis=0), axis=1) < 2 * radii[0])  # no gap in the wall
    env = gym.make("RedundantAvoid-v0", scenario="wall", n_obstacles=5, obstacle_radius=0.6, action_mode="residual")
    obs, info = env.reset(seed=1)
    assert np.allclose(env.unwrapped.observation_layout.obstacles(obs).centers, centers, atol=1e-5)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))  # the controller
        if terminated or truncated:
            break
    print(f"wall of {len(radii)} discs: success={info['is_success']} collided={info['collided']} "
          f"least clearance {info['episode_min_clearance']:.2f}")
    assert info["episode_min_clearance"] > -max(radii)  # a clearance, measured against the whole wall


if __name__ == "__main__":
    main()
