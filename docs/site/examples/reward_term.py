"""A new reward term, added from outside the package: a wrapper that pays for clearance kept from the obstacles.

The env reports every link's clearance in ``info["min_clearance"]``; the wrapper adds ``weight * min(clearance,
cap)`` to the reward and reports the term as ``info["reward_clearance"]``, the way the env reports its own terms
(``info["reward_progress"]``, ...). Run: ``python docs/site/examples/reward_term.py``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import redundant_avoid_env  # noqa: F401  (registers the envs)


class ClearanceReward(gym.Wrapper):
    """Adds ``weight * min(min_clearance, cap)`` to every step's reward (a bonus for keeping away)."""

    def __init__(self, env: gym.Env, weight: float = 0.05, cap: float = 1.0) -> None:
        if not (np.isfinite(weight) and weight >= 0):
            raise ValueError(f"weight must be a finite number >= 0, got {weight!r}")
        if not (np.isfinite(cap) and cap > 0):
            raise ValueError(f"cap must be a finite number > 0, got {cap!r}")
        super().__init__(env)
        self.weight, self.cap = float(weight), float(cap)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        term = self.weight * min(float(info["min_clearance"]), self.cap)  # +inf without obstacles: capped
        info["reward_clearance"] = term
        return obs, float(reward) + term, terminated, truncated, info


def main() -> None:
    plain = gym.make("RedundantAvoidLevel1-v0", action_mode="residual")
    shaped = ClearanceReward(gym.make("RedundantAvoidLevel1-v0", action_mode="residual"), weight=0.05)
    plain.reset(seed=3)
    shaped.reset(seed=3)
    zero = np.zeros(6, np.float32)  # the controller
    for _ in range(20):
        _, r_plain, *_ = plain.step(zero)
        _, r_shaped, _, _, info = shaped.step(zero)
        # Same episode (same seed, same actions): the shaped reward is the env's plus exactly the new term.
        assert np.isclose(r_shaped, r_plain + info["reward_clearance"]), (r_shaped, r_plain)
        assert 0.0 <= info["reward_clearance"] <= 0.05
    print(f"reward_clearance of the last step: {info['reward_clearance']:.4f}")


if __name__ == "__main__":
    main()
