"""Policies for ``RedundantAvoid-v0`` and the library under the command line, in layers (each imports only the ones
below it, then ``redundant_avoid_env``; ``tests/test_import_graph.py`` holds the order):

* :mod:`agents.cli`: the ``redundant-avoid`` command;
* :mod:`agents.training`: :func:`agents.training.train.train` on a :class:`agents.training.config.TrainConfig`,
  imitation, demonstrations, RLlib;
* :mod:`agents.evaluation`: :func:`evaluate` (:mod:`agents.evaluation.harness`), reports, leaderboard, benchmarks;
* :mod:`agents.policies`: :class:`NullSpacePolicy` (the analytic baseline with SB3's ``predict``), the shield, the
  planner, :func:`resolve_policy` / :func:`register_policy` (:mod:`agents.policies.registry`), pickle-free policy
  files (:mod:`agents.policies.model_files`) and run folders (:mod:`agents.policies.run_folder`).
"""

from typing import Any

from .policies.baseline import NullSpacePolicy, settings_of

__all__ = ["NullSpacePolicy", "evaluate", "register_policy", "resolve_policy", "settings_of"]


def __getattr__(name: str) -> Any:
    # Imported on first use: the evaluation harness and the registry are not needed to build a policy.
    if name == "evaluate":
        from .evaluation.harness import evaluate

        return evaluate
    if name in ("register_policy", "resolve_policy"):
        from .policies import registry as policies

        return getattr(policies, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
