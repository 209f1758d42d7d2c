"""A difficulty level: data over a scenario (its env arguments), an episode length and a reward threshold.

A level file defines one :class:`Level`, usually derived from the level before it (:meth:`Level.derive`, as
safety-gymnasium's level files subclass the previous level); :mod:`redundant_avoid_env.levels` lists them and
registers each with Gymnasium (:func:`register_levels`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gymnasium.envs.registration import register, registry

__all__ = ["MAX_EPISODE_STEPS", "REGISTRY_HEADING", "Level", "register_levels"]

#: Every level's ``max_episode_steps`` unless it says otherwise (also the vector env's default).
MAX_EPISODE_STEPS = 200
#: The heading ``gymnasium.pprint_registry()`` lists this package's envs under.
REGISTRY_HEADING = "redundant_avoid_env"


@dataclass(frozen=True)
class Level:
    """A registered difficulty level: its id, env arguments, episode length and reward threshold."""

    env_id: str
    level: int
    kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int = MAX_EPISODE_STEPS
    reward_threshold: float = 0.0

    def derive(self, env_id: str, level: int, reward_threshold: float, max_episode_steps: int | None = None,
               **kwargs: Any) -> Level:
        """The next level: this one's env arguments updated with ``kwargs`` (e.g. another ``scenario``)."""
        steps = self.max_episode_steps if max_episode_steps is None else max_episode_steps
        return Level(env_id, level, {**self.kwargs, **kwargs}, steps, reward_threshold)


def register_levels(*levels: Level) -> dict[str, Level]:
    """Register each level with Gymnasium (once) and return them by id."""
    for level in levels:
        if level.env_id in registry:
            continue
        register(
            id=level.env_id,
            entry_point="redundant_avoid_env.env:RedundantAvoidEnv",
            vector_entry_point="redundant_avoid_env.vector_env:RedundantAvoidVectorEnv",
            max_episode_steps=level.max_episode_steps,
            reward_threshold=level.reward_threshold,
            kwargs=dict(level.kwargs),
            # Gymnasium's PassiveEnvChecker marks its first reset as checked before calling it: if that reset is
            # rejected (a ValueError), every later step raises a TypeError inside the checker. The tests run the
            # full gymnasium.utils.env_checker.check_env instead.
            disable_env_checker=True,
        )
        # pprint_registry() heads a spec's group with its namespace, else with a guess from the entry point ("env"
        # here). A namespaced id ("redundant_avoid_env/RedundantAvoid-v0") would rename the id every user and model
        # config holds, so only the heading is set; lookups go by the id string and are unaffected.
        registry[level.env_id].namespace = REGISTRY_HEADING
    return {level.env_id: level for level in levels}
