"""The reward terms of one step, one formula each (their order: :data:`.settings.REWARD_TERMS`)."""

from __future__ import annotations

from ._compile import _row
from .settings import R_ACTION, R_COLLISION, R_PROGRESS, R_PROXIMITY, R_SMOOTHNESS, R_SUCCESS


@_row
def reward_terms(w, d_prev, distance, reached, hit, action_sq_mean, elapsed, change_sq_mean, link_low,
                 proximity_margin, out):  # pragma: no cover - compiled
    """The reward terms of one step into ``out`` (ordered as :data:`REWARD_TERMS`); returns their sum.

    | term | formula |
    |---|---|
    | progress | ``w · (previous goal distance − goal distance)`` |
    | success | ``+w`` on the step the goal is reached |
    | collision | ``−w`` on every step the arm intersects an obstacle |
    | action | ``−w · mean(a²)`` |
    | smoothness | ``−w · mean((c_t − c_{t−1})²)`` from the second step |
    | proximity | ``−w · Σ_links max(0, 1 − clearance / margin)`` |
    """
    out[R_PROGRESS] = w[R_PROGRESS] * (d_prev - distance)
    out[R_SUCCESS] = w[R_SUCCESS] * (1.0 if reached else 0.0)
    out[R_COLLISION] = -w[R_COLLISION] * (1.0 if hit else 0.0)
    out[R_ACTION] = -w[R_ACTION] * action_sq_mean
    out[R_SMOOTHNESS] = -w[R_SMOOTHNESS] * change_sq_mean if elapsed > 1 else 0.0
    if w[R_PROXIMITY] != 0.0:
        cost = 0.0
        for j in range(link_low.shape[0]):
            cost += max(0.0, 1.0 - link_low[j] / proximity_margin)
        out[R_PROXIMITY] = -w[R_PROXIMITY] * cost
    else:
        out[R_PROXIMITY] = 0.0
    total = out[0]
    for t in range(1, out.shape[0]):
        total = total + out[t]
    return total
