"""Compile the package's kernels ahead of time into its numba cache: ``python -m redundant_avoid_env.warm``
(or ``redundant-avoid warm-cache``; ``scripts/setup.sh`` runs it, and the wheel built after it ships the cache, see
:mod:`redundant_avoid_env._jit`). Without it the first ``gym.make`` + ``reset`` + ``step`` of a fresh install
compiles the task kernel (~20 s idle); with it, it loads the compiled code (~1 s).

Nothing here lists kernels: it runs what users run (every registered level in every action mode and residual gate,
with and without link features, the vector env, the controller, both evaluation protocols, the look-ahead
filter's, the planner's, the safety shield's and the route-choosing policy's kernels). The summary lists each
cached function of the package with its signatures, so one left uncompiled shows up.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

__all__ = ["CachedFunction", "WarmReport", "cached_functions", "main", "warm_cache"]


@dataclass(frozen=True)
class CachedFunction:
    """One ``cache=True`` function of the package after the warm-up."""

    name: str  # module.qualname
    signatures: int  # compiled or loaded in this process
    cache_hits: int  # signatures loaded from the cache
    cache_misses: int  # signatures compiled (and written to the cache)
    cache_path: str
    inlined: bool  # inline="always": compiled into its callers, on its own only when called from Python


@dataclass(frozen=True)
class WarmReport:
    seconds: float
    functions: list[CachedFunction] = field(default_factory=list)

    @property
    def compiled(self) -> list[str]:
        return [f.name for f in self.functions if f.cache_misses]

    @property
    def loaded(self) -> list[str]:
        return [f.name for f in self.functions if f.cache_hits and not f.cache_misses]

    @property
    def unused(self) -> list[str]:
        return [f.name for f in self.functions if not f.signatures and not f.inlined]

    def to_json(self) -> str:
        return json.dumps({"seconds": self.seconds, "functions": [asdict(f) for f in self.functions]}, indent=2)


def cached_functions() -> list[CachedFunction]:
    """Every ``cache=True`` numba function in the package's imported modules, with this process's cache stats."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    out: dict[str, CachedFunction] = {}
    for module_name, module in sorted(sys.modules.items()):
        if module is None or module_name.partition(".")[0] != "redundant_avoid_env":
            continue
        for value in vars(module).values():
            if not isinstance(value, Dispatcher) or isinstance(value._cache, NullCache):
                continue
            name = f"{value.py_func.__module__}.{value.py_func.__qualname__}"
            stats = value.stats
            out[name] = CachedFunction(name, len(value.signatures), sum(stats.cache_hits.values()),
                                       sum(stats.cache_misses.values()), str(stats.cache_path),
                                       value.targetoptions.get("inline") == "always")
    return list(out.values())


def _exercise() -> None:
    import gymnasium as gym
    import numpy as np

    import redundant_avoid_env
    from redundant_avoid_env.arm import PlanarArm
    from redundant_avoid_env.controller import ControllerConfig, NullSpaceController, critical_points
    from redundant_avoid_env.evaluation import rollout_report, rollout_strict
    from redundant_avoid_env.obstacles import advance_obstacles
    from redundant_avoid_env.scenarios import sample_report_instances
    from redundant_avoid_env.task import ACTION_MODES, RESIDUAL_GATES, link_geometry_features

    for env_id in redundant_avoid_env.LEVEL_IDS:
        for mode in ACTION_MODES:
            for gate in RESIDUAL_GATES if mode == "residual" else ("none",):
                for features in (False, True):
                    env = gym.make(env_id, action_mode=mode, residual_gate=gate, link_features=features)
                    env.reset(seed=0)
                    env.step(env.action_space.sample())
                    env.unwrapped.task.look_ahead_clearance()  # the look-ahead filter policy's kernel
                    env.close()
    vec = gym.make_vec("RedundantAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    vec.step(vec.action_space.sample())
    vec.close()

    arm = PlanarArm()
    instances = sample_report_instances(np.random.default_rng(0), 2)
    for config in (ControllerConfig(), ControllerConfig.report(1.5)):
        controller = NullSpaceController(arm, config)
        controller(instances.q0, instances.goal, instances.centers, instances.radii)
        rollout_report(arm, controller, instances, frames=2)
        rollout_strict(arm, controller, instances, frames=2)
    positions = arm.joint_positions_batch(instances.q0)
    active = np.ones(instances.radii.shape, dtype=bool)
    critical_points(positions, instances.centers, instances.radii, active)
    velocities = np.zeros_like(instances.centers)
    advance_obstacles(instances.centers, velocities, instances.radii, 15.0)
    link_geometry_features(positions, instances.centers, velocities, instances.radii, active, arm.link_lengths,
                           instances.q0, np.zeros_like(instances.q0), 0.2)

    from redundant_avoid_env import planning  # the planner policy's kernels (plain numba.njit(cache=True))
    from redundant_avoid_env.scenarios import named_scenario

    planning.plan_instance(named_scenario("failure"))

    from redundant_avoid_env.safety import candidate_spread, shield_commands  # the shield's kernels

    n = instances.q0.shape[1]
    shield_commands(instances.q0, np.zeros_like(instances.q0), np.zeros_like(instances.q0), instances.centers,
                    velocities, instances.radii, active, np.zeros(instances.radii.shape), arm.link_lengths, 0.2,
                    15.0, candidate_spread(n), 2, 0.3, 0.05)
    _exercise_route_choice()


def _exercise_route_choice() -> None:
    """The route-choosing policy's kernels (``agents.policies.route_choice``, which the package cannot import), on a
    level-1 observation with the arguments' types it passes, and the test-time filter's compiled rollout
    (``agents.policies.route_filter``)."""
    import gymnasium as gym
    import numpy as np

    from .config import config_of
    from .controller import NullSpaceController
    from .route_geometry import episode_starts, route_command_batch, route_inputs_batch, route_rollouts
    from .vector_env import RedundantAvoidVectorEnv

    env = gym.make("RedundantAvoidLevel1-v0", action_mode="joint_velocity", obstacle_side_features=True)
    obs, _ = env.reset(seed=0)
    config = config_of(env)
    env.close()
    layout = config.observation_layout
    obs = np.asarray(obs, dtype=np.float64)[None]
    n = config.arm.n_joints
    blocks = ("end_effector", "goal", "obstacles", "link_clearance")
    index = np.array([*(layout.slices[name].start for name in blocks), config.n_obstacles], dtype=np.int64)
    geometry = route_inputs_batch(obs, np.ones((1, n)), np.zeros((1, n)), np.ones(1), np.zeros(1), index,
                                  float(layout.reach), np.asarray(config.link_lengths, dtype=np.float64))
    controller = NullSpaceController(config.arm, config.controller_config)
    route_command_batch(*geometry[1:], np.ones(1, dtype=np.int64), np.array([0.5, 1.0]), np.array([[0.0, 1.0]]), 0.6,
                        controller.params, float(config.max_joint_speed))
    venv = RedundantAvoidVectorEnv(num_envs=1, config=config)
    venv.reset(seed=0)
    route_rollouts(venv.task, np.ones(1, dtype=np.int64), np.full(1, 3), np.array([0.5, 1.0]), np.array([[0.0, 1.0]]),
                   0.6, controller.params, float(config.max_joint_speed))
    venv.close()
    slots = (int(layout.slices[name].start) for name in ("cos_q", "sin_q", "goal"))
    records = np.full((1, n), np.nan)
    episode_starts(obs.astype(np.float32), *slots, records, records, np.full((1, 2), np.nan), 1e-4, np.empty((1, n)),
                   np.empty(1, dtype=bool))


def warm_cache() -> WarmReport:
    """Compile (or load) every kernel the envs, the controller, the evaluation protocols, the look-ahead filter and
    the planner use, so that later processes load them from the cache."""
    import numba.core.config

    from . import _jit

    if numba.core.config.DISABLE_JIT:
        raise RuntimeError("NUMBA_DISABLE_JIT is set: nothing to compile")
    start = time.perf_counter()
    _exercise()
    seconds = time.perf_counter() - start
    functions = cached_functions()
    for path in sorted({f.cache_path for f in functions if f.signatures}):
        _jit.record_in_manifest(path)
    return WarmReport(seconds, functions)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="redundant-avoid warm-cache", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = parser.parse_args(argv)
    report = warm_cache()
    if args.json:
        print(report.to_json())
        return 0
    print(f"numba cache warm in {report.seconds:.1f} s: {len(report.compiled)} compiled, {len(report.loaded)} "
          f"loaded from the cache")
    for f in report.functions:
        if f.signatures:
            state = "compiled" if f.cache_misses else "cached"
            print(f"  {f.name:<48} {f.signatures} signature(s), {state}  ({f.cache_path})")
    if report.unused:
        print(f"  no signature of their own in this process (called only from compiled code, whose cache entry "
              f"holds them, or not used): {', '.join(report.unused)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
