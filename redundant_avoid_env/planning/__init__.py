"""Trajectory optimisation for the arm as a GTSAM factor graph, after GPMP2 (Mukadam et al., IJRR 2018).

The unknowns are the support states ``q_0 … q_T`` (joint vectors), ``steps_per_state`` env steps apart; the graph
holds a tight prior on ``q_0``, ``BetweenFactorVector`` smoothness, one interval ``CustomFactor`` per pair of
supports (joint-speed hinges ``(|Δq_j| − v)₊`` and obstacle hinges ``(ε − d_ik)₊`` of every link ``i`` to every
obstacle ``k`` at ``check_resolution`` points per env step, obstacles at their predicted positions, so no link
tunnels through an obstacle between supports) and a goal ``CustomFactor`` on ``fk(q_T)``; error and Jacobians are
numba-compiled. ``d_ik`` is the exact segment clearance, with gradient ``−n · ∂p/∂q`` at the closest point ``p``.
Obstacles are predicted with the env's own motion and bounces (:func:`predict_centers`). The README ("Planning
around obstacles") has the factor table and the results.

:func:`plan_trajectory` runs Levenberg–Marquardt from several initialisations (straight lines in joint space to
damped-least-squares IK solutions of different bending families, and the start held still) in order of their
initial cost, and keeps the best feasible :class:`Plan`: no collision at ``check_resolution`` points per env step,
the joint-speed limit at every env step, the end-effector within ``goal_tolerance`` of the goal.
:func:`certify` is the offline feasibility oracle (the same planner, a generous budget); :func:`check_trajectory`
the same exact check for any joint trajectory at env steps.

A package along the planner's concerns: :mod:`.settings` (:class:`PlannerConfig`, :data:`CERTIFY_CONFIG`),
:mod:`.factors` (the compiled factor errors, their Jacobians and the IK), :mod:`.checks` (obstacle prediction and the
exact check), :mod:`.problem` (one horizon's factor graph and certificate), :mod:`.initialisation` (the candidates
and their order) and :mod:`.optimiser` (:func:`plan_trajectory`, :func:`certify`). Every public name is
re-exported here.
"""

from __future__ import annotations

# ``X as X``: also importable from here, as before the split, the fixed strides and the private pieces the tests
# and the planner benchmark reach for (the factor graph, the track interpolation, the compiled functions).
from .checks import TrajectoryCheck, check_trajectory, predict_centers, trajectory_clearance
from .checks import _centers_at as _centers_at
from .factors import _goal_error as _goal_error
from .factors import _ik as _ik
from .factors import _interval_error as _interval_error
from .factors import _positions as _positions
from .factors import goal_error, interval_error
from .optimiser import Plan, certify, plan_instance, plan_trajectory
from .problem import _Problem as _Problem
from .settings import CERTIFY_CONFIG, PlannerConfig
from .settings import EARLY_STOP_EVERY as EARLY_STOP_EVERY
from .settings import IK_TRACK_STRIDE as IK_TRACK_STRIDE

__all__ = ["PlannerConfig", "Plan", "plan_trajectory", "plan_instance", "certify", "predict_centers",
           "interval_error", "goal_error", "trajectory_clearance", "CERTIFY_CONFIG", "TrajectoryCheck",
           "check_trajectory"]
