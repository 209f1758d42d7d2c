"""Evaluation: the harness (:func:`.harness.evaluate`), reports, held-out levels, the leaderboard, policy costs
(:mod:`.policy_cost`), env and planner benchmarks (:mod:`.benchmarks`) and video. Uses ``agents.policies``; imports
nothing of ``agents.training`` or ``agents.cli``."""
