"""The envs' ``info`` dicts: numbers only, and batched exactly as Gymnasium's vector envs batch them.

Single env (``RedundantAvoid-v0``):

- every value is a NumPy number: a float is ``np.float64``, a count or code ``np.int64``, a flag a 0-d ``bool``
  array (``np.array(True)``), an array (``controller_action``) its own copy. No strings: the scenario is an
  integer code, ``info["scenario"]``, naming ``metadata["scenarios"][code]`` (:func:`~.config.scenario_name`).
  Clients that turn ``info`` into tensors (TorchRL's info reader reads ``value.dtype``) take every value, and
  Gymnasium's ``SyncVectorEnv`` batches each into an array of its dtype. (A flag is not an ``np.bool_`` scalar:
  Gymnasium's vector envs batch those into ``object`` arrays, not being ``np.number``.)
- the reset info's keys, :data:`RESET_INFO_KEYS`, are a subset of every step's: a step also reports the
  episode's ``scenario`` and ``infeasible_draws``, so clients that preallocate from the reset info (TorchRL's
  vector path) find every key again at each step.

Batched env (:class:`~.vector_env.RedundantAvoidVectorEnv`): :func:`batch_info` builds what Gymnasium's
``VectorEnv._add_info`` gives over the same single envs, key for key: each key an ``(N, ...)`` array of the single
env's dtype with its ``_key`` mask, zeros where the mask is False.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: The keys of the reset info (all also in every step's info): the episode's scenario code, the infeasible draws
#: rejected before its instance, and the start's goal distance and clearance.
RESET_INFO_KEYS = ("scenario", "infeasible_draws", "goal_distance", "min_clearance")

InfoArrays = Mapping[str, NDArray[Any]]


def single_info(arrays: InfoArrays, row: int) -> dict[str, Any]:
    """Row ``row`` of batched info ``arrays`` as a single env's info (see the module docstring for the types)."""
    info: dict[str, Any] = {}
    for key, value in arrays.items():
        if value.ndim > 1:
            info[key] = value[row].copy()
        elif value.dtype == np.bool_:
            info[key] = np.array(value[row])  # 0-d: batched as bool, where an np.bool_ scalar is an object
        else:
            info[key] = value[row]  # np.float64 / np.int64 scalar
    return info


def batch_info(parts: Sequence[tuple[InfoArrays, NDArray[np.bool_]]], num_envs: int) -> dict[str, Any]:
    """Gymnasium's batched info over ``num_envs`` sub-envs where sub-env ``i`` reported, for each part
    ``(arrays, mask)`` with ``mask[i]``, row ``i`` of ``arrays`` (later parts over earlier ones, as successive
    ``_add_info`` calls). A key appears iff some sub-env reported it; its value is zeros except where reported, its
    ``_key`` mask says where. The arrays are the caller's only when one part covers every sub-env (they must not
    be written into afterwards; the task's arrays never are)."""
    present = [(arrays, mask) for arrays, mask in parts if np.any(mask)]
    if len(present) == 1 and np.all(present[0][1]):  # the common step: every sub-env reported every key
        arrays = present[0][0]
        masks = np.ones((len(arrays), num_envs), dtype=bool)  # one allocation, a row (its own mask) per key
        out: dict[str, Any] = {}
        for row, (key, value) in enumerate(arrays.items()):
            out[key] = value
            out["_" + key] = masks[row]
        return out
    # A step in which some sub-env restarted: the first part that has a key makes its array (its rows, zeros
    # elsewhere: one np.where) and its mask (rows of one allocation per part); a later part copies its rows over.
    out = {}
    for arrays, mask in present:
        fresh = [key for key in arrays if key not in out]
        masks = np.empty((len(fresh), num_envs), dtype=bool)
        masks[:] = mask
        fresh_masks = dict(zip(fresh, masks, strict=True))
        for key, value in arrays.items():
            where = mask.reshape((-1,) + (1,) * (value.ndim - 1))
            if key in fresh_masks:
                out[key] = np.where(where, value, np.zeros((), dtype=value.dtype))
                out["_" + key] = fresh_masks[key]
            else:
                np.copyto(out[key], value, where=where)
                out["_" + key] |= mask
    return out


def final_entries(observation: NDArray[np.float32], step_arrays: InfoArrays, done: NDArray[np.bool_]
                  ) -> dict[str, Any]:
    """``SAME_STEP``'s ``final_obs`` (an ``object`` array of the ended sub-envs' last observations, ``None``
    elsewhere), ``final_info`` (their last step's info, batched) and the masks ``_final_obs``, ``_final_info``."""
    num_envs = len(done)
    final_obs = np.full(num_envs, None, dtype=object)
    for i in np.flatnonzero(done):
        final_obs[i] = observation[i].copy()
    return {"final_obs": final_obs, "_final_obs": done.copy(),
            "final_info": batch_info([(step_arrays, done)], num_envs), "_final_info": done.copy()}


def step_values(infos: Mapping[str, Any], key: str) -> NDArray[Any]:
    """``SAME_STEP``: every sub-env's ``key`` from the step just taken, the ended sub-envs' from ``final_info``
    (the top level holds their reset info, without the step's other keys; absent if every sub-env ended)."""
    final = infos.get("final_info")
    if final is None or key not in final:
        return infos[key]
    if key not in infos:
        return final[key]
    ended = infos["_final_info"].reshape((-1,) + (1,) * (final[key].ndim - 1))
    return np.where(ended, final[key], infos[key])
