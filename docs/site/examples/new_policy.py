"""A new policy: one ``register_policy`` line makes it a policy of every front end (evaluate, compare,
record-video, the leaderboard). Here: the controller, slowed to half its speed near obstacles.

Run: ``python docs/site/examples/new_policy.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation.harness import evaluate
from agents.policies.registry import register_policy, resolve_policy


class CautiousController:
    """Residual mode: the action ``a`` is added to the controller's command ``c`` (``residual_scale`` 0.5), so
    ``a = -c`` halves the command. Acts where a link is within ``near`` of an obstacle, else returns zeros (the
    controller exactly)."""

    def __init__(self, env: Any, near: float = 0.6) -> None:
        self.layout = env.unwrapped.observation_layout if hasattr(env, "unwrapped") else env.observation_layout
        self.near = near

    def __call__(self, observations: NDArray[np.float32]) -> NDArray[np.float32]:
        command = self.layout.controller_command(observations)               # (N, n), normalized to [-1, 1]
        clearance = self.layout.block(observations, "link_clearance").min(axis=1)
        close = (clearance < self.near)[:, None]
        return np.where(close, -command, 0.0).astype(np.float32)


register_policy("cautious", CautiousController, env_kwargs={"action_mode": "residual"},
                description="the controller at half speed near obstacles (docs example)")


def main() -> None:
    report = evaluate("cautious", episodes=20, seed=5000, env_id="RedundantAvoidLevel1-v0", n_envs=10)
    print(report.to_markdown())
    assert report.record["config"]["policy"] == "cautious" and report.record["episodes"] == 20
    baseline = evaluate("baseline", episodes=20, seed=5000, env_id="RedundantAvoidLevel1-v0", n_envs=10)
    print(f"cautious {report.success_rate:.2f} vs baseline {baseline.success_rate:.2f} on the same 20 episodes")
    # The registry builds it for any env it is given, like every other policy.
    assert resolve_policy("cautious").env_kwargs == {"action_mode": "residual"}


if __name__ == "__main__":
    main()
