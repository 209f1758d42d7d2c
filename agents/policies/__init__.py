"""Policies: the analytic baseline, the look-ahead filter, the safety shield, the planner, the policy registry
(:mod:`.registry`, ``resolve_policy``) and the files a policy is saved in (:mod:`.model_files`, :mod:`.run_folder`,
:mod:`.sb3_files`). Imports nothing of ``agents.evaluation``, ``agents.training`` or ``agents.cli``."""
