"""The hot path, written once: controller, obstacle motion, task step, reward terms, observation, link features.

A package along the kernels' concerns (each module says what it holds): :mod:`.settings` (the settings arrays' indices
and the packed outputs' rows), :mod:`.geometry` (kinematics, pseudo-inverse, link–obstacle gaps), :mod:`.controller`,
:mod:`.obstacles` (motion, the report's collision rule, look-ahead), :mod:`.reward`, :mod:`.observation`, :mod:`.task`
(:func:`task_update`), :mod:`.sampler` (the strict protocol) and :mod:`.drift` (level 3's); :mod:`._compile` holds
the compile options. Every public name is re-exported here, so ``from redundant_avoid_env import kernels;
kernels.task_update`` keeps working.

Every quantity is a small compiled *row function* named after the concept it computes (numba ``njit``; run
``NUMBA_DISABLE_JIT=1`` to step through them as plain Python):

| concept | function |
|---|---|
| joint positions of ``q`` (``π/2 + cumsum(q)``), angle wrap | :func:`joint_positions`, :func:`wrap_angle` |
| damped least-squares / Moore–Penrose pseudo-inverse | :func:`damped_pseudo_inverse` |
| end-effector straight-line step and its joint velocity ``J_e⁺ ẋ_e`` | :func:`end_effector_motion` |
| the ``end_effector`` action mode: ``J_e⁺ v`` scaled to the joint-speed limit | :func:`end_effector_command_batch` |
| a link and an obstacle: gap, closest point, normal (the one place that knows its shape) | :func:`link_obstacle_gap` |
| exact link–circle clearances of every link and obstacle | :func:`segment_clearances` |
| critical points (``segments``, ``joints_and_midpoints``, ``every_link``) | :func:`critical_points` |
| priorities ``λ_k`` and row weights | :func:`priorities` |
| avoiding speed (constant or velocity damper, obstacle feed-forward) | :func:`avoiding_speed` |
| critical-point Jacobians (their columns: :func:`joint_jacobian_column`) | :func:`point_jacobians` |
| eq. 6 / eq. 8 combination, unilateral targets, optimal null-space tracking | :func:`combine` |
| joint-speed limit | :func:`limit_joint_speed` |
| the whole controller over batch rows (in the caller's work buffers: :func:`controller_rows_in`) | :func:`controller_rows` |
| obstacle motion with wall and base keep-out bounces | :func:`advance_obstacle` |
| collision rules (exact segment clearance / the report's joints and midpoints) | :func:`report_points_clearance` |
| reward terms (:data:`REWARD_TERMS`, one formula each) | :func:`reward_terms` |
| residual gates (``lambda``, ``look_ahead``) | :func:`look_ahead_clearance`, :func:`smooth_lambda` |
| observation, link features, obstacle sides | :func:`observe_rows`, :func:`link_features_row`, :func:`obstacle_sides_row` |
| the ``strict`` protocol's rejection sampler (draws and feasibility) | :func:`sample_strict_rows` |
| the ``drift`` protocol's (level 3) rejection sampler | :func:`sample_drift_rows` |
| the ``crowded`` protocol's (level 2; not re-exported) | :func:`.crowded_sampler.sample_crowded_rows` |

Two batch entry points run them over rows: :func:`controller_batch` (``NullSpaceController``; a loop that runs
the controller at every step calls :func:`controller_batch_in` with its buffers, allocated once) and
:func:`task_update` (``BatchedTask``: load, step and observe in one pass: one compiled copy of the controller for
the env, the vector env and the evaluation protocols, and one dispatch per step). Settings reach the kernels as
float arrays indexed by the ``C_*`` (controller) and ``T_*`` (task) constants: one compiled signature for every
option combination (numba would compile once per distinct tuple of Python values otherwise).

The independent references are elsewhere: the GTSAM ``PlanarArm`` for kinematics, and a numpy twin of the
controller and task under ``tests/oracle/`` that the tests compare against.
"""

from __future__ import annotations

from .controller import (
    avoiding_speed,
    combine,
    controller_batch,
    controller_batch_in,
    controller_rows,
    controller_rows_in,
    controller_workspace,
    critical_points,
    critical_points_batch,
    end_effector_motion,
    limit_joint_speed,
    point_jacobians,
    priorities,
    report_point,
    smooth_lambda,
)
from .drift import N_DRIFT_PARAMS, sample_drift_rows
from .end_effector import end_effector_command_batch
from .geometry import (
    closest_fraction,
    damped_pseudo_inverse,
    damped_two_rows,
    joint_jacobian_column,
    joint_positions,
    joint_positions_at,
    link_gap,
    link_gaps_batch,
    link_obstacle_gap,
    link_point_gap,
    segment_clearances,
    segment_clearances_at,
    wrap_angle,
)
from .observation import link_features_row, observe_rows, obstacle_sides_row
from .obstacles import advance_obstacle, advance_obstacles_batch, look_ahead_clearance, report_points_clearance
from .reward import reward_terms
from .sampler import (
    N_SAMPLING_PARAMS,
    S_BASE_CLEARANCE,
    S_COORDINATE_RANGE,
    S_GOAL_CLEARANCE,
    S_GOAL_MARGIN,
    S_INNER_REACH,
    S_MAX_ATTEMPTS,
    S_RADIUS,
    S_REACH,
    S_SPEED_HIGH,
    S_SPEED_LOW,
    S_START_CLEARANCE,
    next_double,
    sample_strict_rows,
    uniform,
)
from .settings import *  # noqa: F403 - the settings indices, option codes, reward terms and pack rows
from .settings import CODES, REWARD_TERMS, controller_params
from .task import (
    TaskScene,
    TaskSettings,
    TaskStarts,
    TaskState,
    link_features_batch,
    look_ahead_batch,
    task_rows,
    task_update,
)
