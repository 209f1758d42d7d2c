"""One planning problem over a horizon: its GTSAM factor graph (prior, smoothness, interval and goal factors) and
the exact certificate of a solution."""

from __future__ import annotations

import math

import gtsam
import numpy as np
from numpy.typing import NDArray

from ..arm import joint_positions_batch
from .checks import _centers_at, _interpolate, trajectory_clearance
from .factors import _goal_callback, _interval_callback
from .settings import PlannerConfig

FloatArray = NDArray[np.float64]


def _key(t: int) -> int:
    return gtsam.symbol("q", t)


class _Problem:
    """One planning problem: its factor graph and the exact certificate."""

    def __init__(self, q0: FloatArray, goal: FloatArray, track: FloatArray, radii: FloatArray, lengths: FloatArray,
                 config: PlannerConfig) -> None:
        self.q0, self.goal, self.track, self.radii, self.lengths, self.config = q0, goal, track, radii, lengths, config
        n, k = q0.shape[0], radii.shape[0]
        sps = config.steps_per_state
        self.n_sub = config.check_resolution * sps  # the certificate's points: what is checked is optimised
        vmax = config.speed_fraction * config.max_joint_speed * sps
        eps = config.safety_margin
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.PriorFactorVector(_key(0), q0, gtsam.noiseModel.Isotropic.Sigma(n, config.prior_sigma)))
        smooth = gtsam.noiseModel.Isotropic.Sigma(n, config.smooth_sigma)
        zero = np.zeros(n)
        sigmas = np.concatenate((np.full(n, config.hinge_sigma), np.full(self.n_sub * n * k, config.hinge_sigma)))
        hinge_noise = gtsam.noiseModel.Diagonal.Sigmas(sigmas)
        for t in range(config.n_intervals):
            graph.add(gtsam.BetweenFactorVector(_key(t), _key(t + 1), zero, smooth))
            times = t * sps + sps * (np.arange(1, self.n_sub + 1) / self.n_sub)
            sub_centers = np.ascontiguousarray(_centers_at(track, times)) if k else np.zeros((self.n_sub, 0, 2))
            graph.add(gtsam.CustomFactor(hinge_noise, [_key(t), _key(t + 1)],
                                         _interval_callback(sub_centers, radii, lengths, eps, vmax)))
        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(2, config.goal_sigma), [_key(config.n_intervals)],
                                     _goal_callback(goal, lengths)))
        self.graph = graph

    def values(self, states: FloatArray) -> gtsam.Values:
        values = gtsam.Values()
        for t, q in enumerate(states):
            values.insert(_key(t), np.ascontiguousarray(q, dtype=np.float64))
        return values

    def states(self, values: gtsam.Values) -> FloatArray:
        return np.array([values.atVector(_key(t)) for t in range(self.config.n_intervals + 1)])

    def certificate(self, states: FloatArray) -> tuple[bool, bool, bool, float, float]:
        """(collision_free, goal_reached, speed_ok, goal_error, min_clearance) by the exact fine check."""
        config = self.config
        sps, res = config.steps_per_state, config.check_resolution
        steps = _interpolate(states, sps)
        fine = _interpolate(steps, res)
        if self.radii.size:
            times = np.arange(fine.shape[0]) / res
            clearance = float(trajectory_clearance(fine, self.lengths, _centers_at(self.track, times),
                                                   self.radii).min())
        else:
            clearance = math.inf
        speed_ok = bool(np.all(np.abs(np.diff(steps, axis=0)) <= config.max_joint_speed + 1e-9))
        end = joint_positions_batch(states[-1:], self.lengths)[0, -1]
        error = float(np.hypot(*(end - self.goal)))
        finite = bool(np.all(np.isfinite(states)))
        return (finite and clearance > 0.0), (finite and error <= config.goal_tolerance), speed_ok, error, clearance

