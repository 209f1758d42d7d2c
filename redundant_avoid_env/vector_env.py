"""``RedundantAvoidVectorEnv``: ``N`` arms stepped at once by the batched kernels.

``gym.make_vec("RedundantAvoid-v0", num_envs=N, vectorization_mode="vector_entry_point")`` builds it. Sub-env ``i``
is the same episode stream as a single ``RedundantAvoid-v0`` seeded with ``seed + i``: each sub-env owns its
``np_random`` and only its resets draw from it, so observations, rewards and infos agree to floating-point noise.

Autoreset (``autoreset_mode``, also as a string such as ``"SameStep"``; Gymnasium's conventions, the README's
table): ``NEXT_STEP`` (default) returns a finished sub-env's last observation and restarts it on the next
``step``, which ignores its action and returns reward 0; ``SAME_STEP`` returns the next episode's first observation
at once, with the last one and its info in ``infos["final_obs"]`` and ``infos["final_info"]``; ``DISABLED``
restarts nothing: ``reset(options={"reset_mask": ...})``, and stepping a finished sub-env raises
``gymnasium.error.ResetNeeded`` (changing nothing).

``infos`` is, key for key, what Gymnasium's ``SyncVectorEnv`` gives over single ``RedundantAvoid-v0`` envs in the
same mode (:mod:`~redundant_avoid_env.info`): ``(N, ...)`` arrays of the single env's dtypes with ``_key`` masks,
zeros where a mask is False. A sub-env that restarts in a step (``NEXT_STEP``: the one that ended in the last step;
``SAME_STEP``: the one that ends now) reports its reset info there (``scenario``, ``infeasible_draws``,
``goal_distance``, ``min_clearance``), the step's other keys masked out; ``SAME_STEP``'s ended episode's last info
is in ``final_info`` (masks ``_final_info``, ``_final_obs``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from numpy.typing import NDArray

from . import validation
from .config import EnvConfig, build_config, scenario_code, scenario_codes
from .env import RedundantAvoidEnv, check_options, draw_checked, scene_frame, validate_action
from .info import EPISODE_INFO, PackedInfo, batch_info, episode_block, final_entries, reset_info
from .levels import MAX_EPISODE_STEPS  # the registrations' episode length
from .rendering import TRAIL_POINTS
from .scenarios import bit_generator_addresses, get_scenario


def autoreset_mode_of(value: AutoresetMode | str) -> AutoresetMode:
    """``value`` as an :class:`AutoresetMode` (its value ``"next_step"`` etc. or its name ``"NEXT_STEP"`` too)."""
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        for mode in AutoresetMode:
            if value in (mode.value, mode.name):
                return mode
    raise ValueError(f"autoreset_mode must be one of {[m.value for m in AutoresetMode]} (an AutoresetMode), "
                     f"got {value!r}")


class RedundantAvoidVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~redundant_avoid_env.env.RedundantAvoidEnv` as one batched env.

    Args:
        num_envs: number of sub-envs ``N >= 1``.
        max_episode_steps: truncation length (the single env gets it from its registration's ``TimeLimit``).
        render_mode: ``None`` or ``"rgb_array"``; ``render()`` returns a tuple of frames of ``render_env_indices``.
        render_env_indices: the sub-envs to render (default: sub-env 0).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default), ``SAME_STEP`` or ``DISABLED`` (module docstring).
        config: an :class:`~redundant_avoid_env.config.EnvConfig`, or instead
        other keyword arguments: exactly those of :class:`RedundantAvoidEnv`.

    ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (a list seeds each one). ``reset(options=...)`` takes the
    single env's options, applied to every sub-env, or ``{"env_options": [dict | None, ...]}`` with one entry per
    sub-env; ``"reset_mask"`` (bool ``(N,)``) resets only some sub-envs.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP,
                "scenarios": RedundantAvoidEnv.metadata["scenarios"]}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        render_env_indices: Sequence[int] = (0,),
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        config: EnvConfig | None = None,
        **settings: Any,
    ) -> None:
        validation.integer_in_range("num_envs", num_envs, 1)
        validation.integer_in_range("max_episode_steps", max_episode_steps, 1)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        indices = [int(i) for i in render_env_indices]
        if any(not 0 <= i < num_envs for i in indices) or not indices:
            raise ValueError(f"render_env_indices must be non-empty indices in [0, {num_envs - 1}], got {indices}")
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self.config = build_config(config, settings)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode, "scenarios": scenario_codes()}
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        self.render_env_indices = indices
        self.task = self.config.make_task(self.num_envs)
        self.observation_layout = self.config.observation_layout
        self.single_action_space, self.single_observation_space = self.config.spaces()
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self._generators: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._forget_addresses()
        self._has_reset = False
        #: Sub-envs whose episode ended in the last step (NEXT_STEP: restarted by the next step; DISABLED: must
        #: be reset before they are stepped again).
        self._ended = np.zeros(self.num_envs, dtype=bool)
        #: Each sub-env's episode: its scenario code and the draws rejected before its instance (in every info), as
        #: one (2, N) block (info.EPISODE_INFO); replaced, never written into: infos hold it.
        self._episode = episode_block(np.zeros(self.num_envs), np.zeros(self.num_envs))
        self._trails: dict[int, deque[NDArray[np.float64]]] = {i: deque(maxlen=TRAIL_POINTS) for i in indices}
        self._renderers: dict[int, Any] = {}
        self.closed = False

    @property
    def settings(self) -> EnvConfig:
        """The former name of :attr:`config`."""
        return self.config

    # ------------------------------------------------------------------------------------------------------
    @property
    def np_random(self) -> np.random.Generator:  # type: ignore[override]
        return self._generators[0]

    @property
    def sub_env_generators(self) -> list[np.random.Generator]:
        """Each sub-env's random generator (the only source of randomness, used at resets)."""
        return self._generators

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        # Every row's seed and options are checked before any generator is replaced or drawn from, whatever the
        # reset_mask: a rejected reset leaves every sub-env (RNG and episode) as it was.
        seeds = validation.check_seeds(seed, self.num_envs)
        mask, per_env, options = validation.check_vector_options(options, self.num_envs, self._has_reset)
        if per_env is None:
            checked = [check_options(self.config, options)] * self.num_envs  # shared: one check for every row
        else:
            checked = [validation.labelled(f"options['env_options'][{i}]", check_options, self.config, row_options)
                       for i, row_options in enumerate(per_env)]
        for i, s in enumerate(seeds or ()):
            if s is not None:
                self._generators[i] = seeding.np_random(int(s))[0]
        rows = np.flatnonzero(mask)
        self._load(rows, checked)
        self._has_reset = True
        self._ended[rows] = False
        for i in self._trails:
            if mask[i]:
                self._trails[i] = deque([self.task.positions[i, -1].copy()], maxlen=TRAIL_POINTS)
        # As SyncVectorEnv: the reset sub-envs' reset infos.
        return self.task.observe(), batch_info([(self._reset_arrays(), mask)], self.num_envs)

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self._has_reset:
            raise gym.error.ResetNeeded("Call reset() before step().")
        action_array = validate_action(actions, (self.num_envs, self.config.action_dim))
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and np.any(self._ended):
            raise gym.error.ResetNeeded(
                f"sub-envs {np.flatnonzero(self._ended).tolist()} have ended (autoreset_mode=DISABLED): reset them "
                "with reset(options={'reset_mask': mask}) before stepping"
            )
        # NEXT_STEP: the rows that ended last step are stepped with the rest (a wasted row, not a branch) and
        # then restarted, so their action is ignored, as in Gymnasium's SyncVectorEnv.
        restart = self._ended.copy() if mode == AutoresetMode.NEXT_STEP else None
        restarting = restart is not None and bool(restart.any())
        reload, reload_rejected = None, None
        if restarting and self._compiled(self.config.scenario):
            # A compiled scenario's restarts start in the step's own pass (drawn first: the step draws nothing).
            *reload, reload_rejected = self._draw_compiled(self.config.scenario, np.flatnonzero(restart))
        reward, terminated, step_info = self.task.step(action_array, reload)
        # The stepped episodes' info (before any restart changes the episode entries).
        step_arrays = PackedInfo.of(step_info).then(EPISODE_INFO, (self._episode,))
        # As Gymnasium's TimeLimit (so as the single env): truncated at the limit even when also terminated.
        truncated = self.task.elapsed >= self.max_episode_steps
        done = terminated | truncated
        for i in self._trails:  # (a restarted row's trail starts again in _started)
            self._trails[i].append(self.task.positions[i, -1].copy())
        # The info is SyncVectorEnv's over single envs (info.batch_info): a sub-env restarting in this step
        # reports its reset info, the others their step's.
        if mode == AutoresetMode.SAME_STEP:
            observation = self.task.observe()
            if done.any():
                final = final_entries(observation, step_arrays, done)
                self._restart(np.flatnonzero(done))
                observation[done] = self.task.observe()[done]
                infos = {**final, **batch_info([(step_arrays, ~done), (self._reset_arrays(), done)], self.num_envs)}
            else:  # (mask None: every sub-env reported the step, the info's arrays are the task's)
                infos = batch_info([(step_arrays, None)], self.num_envs)
        else:
            started = None
            if restarting:
                reward[restart] = 0.0
                terminated[restart] = False
                truncated[restart] = False
                done[restart] = False
                if reload is None:
                    self._restart(np.flatnonzero(restart))
                else:
                    self._started(reload[0], reload_rejected)
                started = restart
            observation = self.task.observe()
            self._ended = done
            if started is None:
                infos = batch_info([(step_arrays, None)], self.num_envs)
            else:
                infos = batch_info([(step_arrays, ~started), (self._reset_arrays(), started)], self.num_envs)
        return observation, reward, terminated, truncated, infos

    def _load(self, rows: NDArray[np.int64], checked: Sequence[tuple[str, dict[str, Any]]]) -> None:
        """New episodes in ``rows`` from their own generators, under the checked ``(scenario, pins)`` of each
        sub-env (indexed by sub-env); their scenario codes and rejected draws into the episode entries."""
        name = checked[rows[0]][0] if len(rows) else self.config.scenario
        if self._compiled(name) and all(checked[i] == (name, {}) for i in rows):  # e.g. the default scenario's
            *arrays, rejected = self._draw_compiled(name, rows)
            self.task.load_arrays(*arrays)
        else:
            draws = [draw_checked(self.config, self._generators[i], *checked[i]) for i in rows]
            self.task.load(rows, [instance for instance, _ in draws])
            rejected = np.array([r for _, r in draws], dtype=np.int64)
        self._set_episodes(rows, [scenario_code(checked[i][0]) for i in rows], rejected)

    def _restart(self, rows: NDArray[np.int64]) -> None:
        """New episodes in ``rows`` (the env's own scenario); their render trails."""
        self._load(rows, [(self.config.scenario, {})] * self.num_envs)
        self._restart_trails(rows)

    def _started(self, rows: NDArray[np.int64], rows_rejected: NDArray[np.int64]) -> None:
        """The episode entries and render trails of the env's own scenario's episodes just started in ``rows`` by
        the step itself (compiled draws, loaded in the step's pass)."""
        self._set_episodes(rows, scenario_code(self.config.scenario), rows_rejected)
        self._restart_trails(rows)

    def _set_episodes(self, rows: NDArray[np.int64], codes: Any, rejected: NDArray[np.int64]) -> None:
        """The episode entries of ``rows``: their scenario codes and rejected draws (in a new block)."""
        episode = self._episode.copy()
        episode[0, rows] = codes
        episode[1, rows] = rejected
        self._episode = episode

    def _restart_trails(self, rows: NDArray[np.int64]) -> None:
        for i in set(self._trails).intersection(rows.tolist()):
            self._trails[i] = deque([self.task.positions[i, -1].copy()], maxlen=TRAIL_POINTS)

    def _reset_arrays(self) -> PackedInfo:
        """Every sub-env's reset info as of now (:data:`~.info.RESET_INFO_KEYS`), batched."""
        return reset_info(self._episode, self.task.goal_distance, self.task.min_clearance)

    @staticmethod
    def _compiled(scenario: str) -> bool:
        """Whether ``scenario`` draws its instances compiled (:meth:`~.scenarios.Scenario.sample_rows`)."""
        return get_scenario(scenario).compiled

    def _draw_compiled(self, scenario: str, rows: NDArray[np.int64]) -> tuple[np.ndarray, ...]:
        """A compiled scenario's next instances of ``rows``: each row's instance drawn from its own generator (the
        same numbers as ``draw_instance``), as ``(rows, q0, goal, centers, velocities, radii, counts)`` for
        ``BatchedTask.load_arrays``, and the rejected draws per row."""
        generators = self._generators
        owners = self._address_owners
        stale = [i for i in rows.tolist() if owners[i] is not generators[i]]
        if stale:  # a generator replaced (seeded, or set by the user): its addresses again
            self._addresses[stale] = bit_generator_addresses([generators[i] for i in stale])
            for i in stale:
                owners[i] = generators[i]
        drawn = get_scenario(scenario).sample_rows(self._addresses[rows], self.config)
        assert drawn is not None
        q0, goal, centers, velocities, radii, rejected = drawn
        counts = np.full(len(rows), centers.shape[1], dtype=np.int64)
        return rows, q0, goal, centers, velocities, radii, counts, rejected

    def _forget_addresses(self) -> None:
        # The bit generators' C addresses (kernels.sample_strict_rows draws through them), with the generators they
        # belong to: an address is used only while that very generator is the row's (and so alive).
        self._addresses = np.zeros((self.num_envs, 3), dtype=np.uint64)  # (bit_generator_addresses)
        self._address_owners: list[np.random.Generator | None] = [None] * self.num_envs

    # ------------------------------------------------------------------------------------------------------
    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode: pass render_mode='rgb_array'.")
            return None
        if not self._has_reset:
            raise gym.error.ResetNeeded("Call reset() before render().")
        from .rendering import ArmRenderer

        frames = []
        for i in self.render_env_indices:
            if i not in self._renderers:
                self._renderers[i] = ArmRenderer(self.render_mode, render_fps=self.metadata["render_fps"])
            frames.append(self._renderers[i].render(scene_frame(self.task, i, np.array(self._trails[i]))))
        return tuple(frames)

    # Copies (deepcopy, pickle) continue every episode; renderers (pygame surfaces) are not copied: a copy makes its
    # own.
    # Nor are the generators' C addresses: a copy's generators are other objects.
    def __getstate__(self) -> dict[str, Any]:
        state = {**self.__dict__, "_renderers": {}}
        del state["_addresses"], state["_address_owners"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._forget_addresses()

    def close_extras(self, **kwargs: Any) -> None:
        # (getattr: Gymnasium 1.2's __del__ closes even an env whose constructor raised)
        for renderer in getattr(self, "_renderers", {}).values():
            renderer.close()
        self._renderers = {}

    def __repr__(self) -> str:
        return (f"RedundantAvoidVectorEnv(num_envs={self.num_envs}, scenario={self.config.scenario!r}, "
                f"action_mode={self.config.action_mode!r}, autoreset_mode={self.autoreset_mode.name})")

