"""Input checks shared by the single env, the vector env, the SB3 adapter and the controller settings.

Every check raises a short ``ValueError`` naming the parameter and the allowed range *before* anything changes,
so a rejected call leaves the env as it was. Real numbers are real (:func:`real_number`, :func:`real_array`: no
strings, bools, complex numbers or objects, which numpy would convert). Nothing here imports the rest of the
package (the controller and the env both call in), so the helpers take plain values. :func:`json_safe` turns
results into strict JSON (``min_clearance`` is ``+inf`` with no obstacle in the scene).
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: ``damping`` (the damped least-squares ``μ``) is 0 (exact pseudo-inverse by SVD) or in this range. Below it the
#: damped Gram matrix ``J Jᵀ + μ² I`` of a rank-deficient task Jacobian is singular in float64 (NaN from
#: ``μ = 1e-8``, measured on ``arm_blocked`` with ``checked_points="every_link"``); above it ``μ²`` heads for
#: overflow (NaN at reset from ``μ ≈ 1.4e154``) long after the controller has stopped moving the arm.
DAMPING_RANGE = (1e-3, 1e3)
#: Each link length must lie in this range (squared lengths and Gram matrices stay far from under/overflow).
LINK_LENGTH_RANGE = (1e-3, 1e3)
#: The named scenarios are the report's: six joints, goals up to 7.5 per coordinate from the base.
NAMED_SCENARIO_JOINTS = 6
NAMED_SCENARIO_MIN_REACH = 7.5
#: The random (``strict``) protocol must find a goal in its coordinate square inside the arm's reachable annulus
#: with at least this probability per draw (the default arm: ~1.0), else 10 000 draws are likely to fail.
MIN_GOAL_SHARE = 0.005
#: How many bad rows an error message lists.
MAX_ROWS_NAMED = 8


def _is_real_scalar(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def real_number(name: str, value: Any) -> float:
    """``value`` as a float if it is a real number (not a string, bool or complex), else a ``ValueError``."""
    if not _is_real_scalar(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def number_in_range(name: str, value: Any, low: float, high: float = math.inf, low_inclusive: bool = False,
                    high_inclusive: bool = True) -> float:
    """A finite real number in the range, as a float; the error names ``name`` and the range."""
    number = real_number(name, value)
    above = number >= low if low_inclusive else number > low
    below = number <= high if high_inclusive else number < high
    if not (math.isfinite(number) and above and below):
        interval = f"{'[' if low_inclusive else '('}{low}, {high}{']' if high_inclusive else ')'}"
        raise ValueError(f"{name} must be a finite number in {interval}, got {value!r}")
    return number


def integer_in_range(name: str, value: Any, low: int, high: int | None = None) -> int:
    """An integer (numpy integers too, not bools) in ``[low, high]`` (``high=None``: no upper bound), as an int."""
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < low
            or (high is not None and value > high)):
        span = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be an integer {span}, got {value!r}")
    return int(value)


def ordered_pair(name: str, value: Any, low: float, high: float = math.inf, low_inclusive: bool = True
                 ) -> tuple[float, float]:
    """A range ``(lo, hi)`` of two finite real numbers with ``low <= lo <= hi <= high`` (``low < lo`` if not
    ``low_inclusive``), as floats; the error names ``name`` and the constraint."""
    try:
        lo, hi = (real_number(name, v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers (lo, hi), got {value!r}") from None
    above = lo >= low if low_inclusive else lo > low
    if not (math.isfinite(lo) and math.isfinite(hi) and above and lo <= hi <= high):
        upper = f" <= {high}" if math.isfinite(high) else ""
        raise ValueError(f"{name} must satisfy {low} {'<=' if low_inclusive else '<'} lo <= hi{upper}, "
                         f"got {value!r}")
    return lo, hi


def real_array(name: str, value: Any) -> NDArray[np.float64]:
    """``value`` as a float64 array if all its entries are real numbers, else a ``ValueError`` naming ``name``.

    ``np.asarray(value, dtype=float)`` would accept ``"0.5"``, ``True`` and (with a warning) ``1+2j``."""
    if isinstance(value, (list, tuple)) and not _all_real_leaves(value):  # numpy would turn [True, 0.0] into floats
        raise ValueError(f"{name} must be an array of real numbers, got {_short(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise ValueError(f"{name} must be an array of real numbers, got {_short(value)}") from None
    if raw.dtype.kind == "O":
        flat = raw.reshape(-1).tolist() if raw.ndim else [raw.item()]
        if not all(_is_real_scalar(v) for v in flat):
            raise ValueError(f"{name} must be an array of real numbers, got {_short(value)}")
        return raw.astype(np.float64)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be an array of real numbers (not {raw.dtype.kind!r}-kind "
                         f"{raw.dtype}), got {_short(value)}")
    return raw.astype(np.float64, copy=True)


def _all_real_leaves(value: Any) -> bool:
    if isinstance(value, (list, tuple)):
        return all(_all_real_leaves(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iufO"  # object arrays are checked element-wise afterwards
    return _is_real_scalar(value)


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_action(action: Any, shape: tuple[int, ...] | None, name: str = "action") -> NDArray[np.float64]:
    """The action as float64 of ``shape``; a ``ValueError`` for another shape, non-real or non-finite entries.

    For a batch ``(N, n)`` the message names the first few bad rows instead of printing the whole batch."""
    if action is None:
        raise ValueError(f"{name} must be an array of shape {shape} of real numbers, got None")
    array = real_array(name, action)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    finite = np.isfinite(array)
    if not finite.all():
        if array.ndim == 2:
            rows = np.flatnonzero(~finite.all(axis=1))
            listed = ", ".join(str(int(r)) for r in rows[:MAX_ROWS_NAMED])
            more = f" and {rows.size - MAX_ROWS_NAMED} more" if rows.size > MAX_ROWS_NAMED else ""
            raise ValueError(f"{name} must be finite (no NaN or inf): rows [{listed}]{more} of {array.shape[0]} "
                             f"are not")
        raise ValueError(f"{name} must be finite (no NaN or inf), got {_short(array.tolist())}")
    return array


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``None`` or a non-negative integer (numpy integers too, not bools), else a ``ValueError``."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def check_seeds(seed: Any, n: int) -> list[int | None] | None:
    """The vector env's ``seed``: ``None``, an integer (row ``i`` gets ``seed + i``) or ``n`` seeds."""
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        first = check_seed(seed)
        assert first is not None
        return [first + i for i in range(n)]
    if isinstance(seed, (str, bytes)) or not isinstance(seed, Sequence | np.ndarray):
        raise ValueError(f"seed must be None, an integer >= 0 or a list of {n} of them, got {_short(seed)}")
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be an int or a list of {n} seeds, got {len(seeds)}")
    return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]


def dataclass_from_dict(cls: Any, values: Any, what: str) -> Any:
    """``cls(**values)`` for a settings dataclass read from a file; ``ValueError`` naming unknown keys and the
    known ones (``what``: e.g. "shield settings")."""
    if not isinstance(values, Mapping):
        raise ValueError(f"{what} must be an object {{name: value}}, got {_short(values)}")
    known = set(cls.__dataclass_fields__)
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; known: {sorted(known)}")
    return cls(**dict(values))


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def check_damping(damping: Any) -> float:
    """``damping`` is 0 (exact pseudo-inverse) or in :data:`DAMPING_RANGE`."""
    value = real_number("damping", damping)
    low, high = DAMPING_RANGE
    if value != 0.0 and not (low <= value <= high):
        raise ValueError(f"damping must be 0 (exact pseudo-inverse) or in [{low}, {high}], got {damping!r}")
    return value


def check_controller_numbers(config: Any, float_fields: Sequence[str], bool_fields: Sequence[str]) -> None:
    """The controller settings' number fields are real numbers (not strings or bools), its flags bools, and
    ``damping`` is in its range; the finer range checks stay with the settings."""
    for name in float_fields:
        real_number(name, getattr(config, name))
    for name in bool_fields:
        check_bool(name, getattr(config, name))
    check_damping(config.damping)


def check_link_lengths(link_lengths: NDArray[np.float64]) -> None:
    """Every link in :data:`LINK_LENGTH_RANGE` (the arm already checked they are finite and > 0)."""
    low, high = LINK_LENGTH_RANGE
    lengths = np.asarray(link_lengths, dtype=np.float64)
    if np.any(lengths < low) or np.any(lengths > high):
        raise ValueError(f"link_lengths must each be in [{low}, {high}], got {lengths.tolist()}")


@functools.lru_cache(maxsize=64)
def goal_share(reach: float, inner_reach: float, margin: float, half: float) -> float:
    """Share of the square ``[-half, half]²`` in the annulus ``inner + margin <= |g| <= reach - margin``, on a
    fixed grid (deterministic)."""
    axis = (np.arange(400) + 0.5) / 400 * 2 * half - half
    norm = np.hypot(axis[:, None], axis[None, :])
    return float(np.mean((norm >= inner_reach + margin) & (norm <= reach - margin)))


def check_moving_obstacles_in_box(centers: NDArray[np.float64], velocities: NDArray[np.float64],
                                  radii: NDArray[np.float64], half_width: float, name: str) -> None:
    """Moving obstacles must start inside the box ``|x|, |y| <= w - r`` they bounce in (and that box must be at
    least 0.5 wide, so one step of at most 1.0 per axis reflects back inside): else the wall reflection would
    make them jump. Static obstacles may sit anywhere (the ``free`` scenario's is out of reach on purpose)."""
    if radii.size == 0:
        return
    moving = np.any(velocities != 0.0, axis=-1)
    limit = half_width - radii
    bad = moving & (np.any(np.abs(centers) > limit[:, None], axis=-1) | (limit < 0.5))
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: moving obstacle {k} at {centers[k].tolist()} (radius {radii[k]:g}) must start with "
            f"|x|, |y| <= workspace_half_width - radius = {limit[k]:g} (and that bound >= 0.5), the box it "
            f"bounces in; got workspace_half_width={half_width:g}"
        )


def json_safe(value: Any) -> Any:
    """``value`` as strict JSON data: non-finite floats (``min_clearance`` is ``+inf`` with no obstacle) become
    ``None``, numpy scalars and arrays plain Python values, tuples lists, keys strings.

    Use it for every JSON a script writes: ``json.dumps(json_safe(record), allow_nan=False)``."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def dumps_json(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`json_safe` ``(value)``, refusing anything that is still not strict JSON."""
    import json

    return json.dumps(json_safe(value), allow_nan=False, **kwargs)


def check_reset_motion(scenario: str, pins: dict[str, NDArray[np.float64]], fixed: Any,
                       half_width: float, random_radius: float, coordinate_range: float = 10.0) -> None:
    """Before a reset draws anything: the episode's moving obstacles start inside their bounce box, whether their
    centres are pinned (``options['centers']``), the scenario's ``fixed`` instance's (an ``Instance``; ``None`` if
    it samples), or drawn in ``[-c, c]²`` with pinned velocities."""
    if "centers" in pins:
        check_moving_obstacles_in_box(pins["centers"], pins["velocities"], pins["radii"], half_width,
                                      "options['centers']")
    elif fixed is not None:
        velocities = pins.get("velocities", fixed.velocities)
        radii = pins.get("radii", fixed.radii)
        label = "options['velocities']" if "velocities" in pins else f"options['scenario']={scenario!r}"
        check_moving_obstacles_in_box(fixed.centers, velocities, radii, half_width, label)
    elif "velocities" in pins and np.any(pins["velocities"] != 0.0):
        radius = float(np.max(pins["radii"])) if "radii" in pins and pins["radii"].size else random_radius
        if half_width - radius < coordinate_range:
            raise ValueError(
                f"options['velocities']: moving obstacles drawn in [-{coordinate_range:g}, {coordinate_range:g}]² "
                f"need workspace_half_width >= {coordinate_range:g} + radius = {coordinate_range + radius:g} (the box "
                f"they bounce in), got {half_width:g}"
            )


def labelled(label: str, check: Any, *args: Any) -> Any:
    """``check(*args)``, with a ``ValueError``'s message prefixed by ``label`` (e.g. the sub-env's row)."""
    try:
        return check(*args)
    except ValueError as error:
        if label == "options":
            raise
        raise ValueError(f"{label}: {error}") from None


def check_vector_options(options: Any, n: int, has_reset: bool
                         ) -> tuple[NDArray[np.bool_], list[Any] | None, dict[str, Any]]:
    """The vector env's reset options split into ``reset_mask (n,)``, per-row ``env_options`` (or ``None``) and the
    shared options; the per-row contents are checked by the env (every row, whatever the mask)."""
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None, got {_short(options)}")
    options = dict(options or {})
    raw_mask = options.pop("reset_mask", None)
    if raw_mask is None:
        mask = np.ones(n, dtype=bool)
    else:
        array = np.asarray(raw_mask)
        if array.dtype.kind not in "biu" or (array.dtype.kind != "b" and not np.isin(array, (0, 1)).all()):
            raise ValueError(f"options['reset_mask'] must be {n} bools, got {_short(raw_mask)}")
        mask = array.astype(bool)
        if mask.shape != (n,):
            raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
    if not has_reset and not np.all(mask):
        raise ValueError("the first reset must reset every sub-env: drop options['reset_mask']")
    per_env = options.pop("env_options", None)
    if per_env is not None:
        if options:
            raise ValueError("give either options['env_options'] (one dict per sub-env) or shared options")
        if isinstance(per_env, (str, bytes, dict)) or not isinstance(per_env, Sequence | np.ndarray):
            raise ValueError(f"options['env_options'] must be a list of {n} dicts or None, got {_short(per_env)}")
        per_env = list(per_env)
        if len(per_env) != n:
            raise ValueError(f"options['env_options'] must have {n} entries, got {len(per_env)}")
    return mask, per_env, options
