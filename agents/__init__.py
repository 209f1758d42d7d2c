"""Policies for ``RedundantAvoid-v0`` and the library under the command line.

* :class:`NullSpacePolicy`: the analytic baseline with SB3's ``predict``;
* :func:`evaluate` (:mod:`agents.evaluation.harness`): any policy on seeded episodes, a report with Markdown and JSON;
* :func:`resolve_policy` / :func:`register_policy` (:mod:`agents.policies.registry`): the one policy registry;
* :mod:`agents.policies.model_files` (pickle-free policy files), :mod:`agents.policies.run_folder` (training run folders),
  :mod:`agents.cli` (the ``redundant-avoid`` command).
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
