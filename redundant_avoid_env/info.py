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

Both are built from a :class:`PackedInfo`: the task's info as the kernel wrote it, a few 2-D blocks (floats, ints,
flags: one row per key, one column per sub-env), with an :class:`InfoLayout` saying which row of which block each
key is. Work is then per block, not per key: a step in which some sub-env restarts zeroes the restarted columns of
each block once (one ``np.where``), copies a restarted sub-env's reset values over by block where rows allow, and
builds all masks in one allocation; the single env decides each block's kind of value (number, flag, array) once.
The plans (which key goes where) are made once per layout and cached.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

#: The keys of the reset info (all also in every step's info): the episode's scenario code, the infeasible draws
#: rejected before its instance, and the start's goal distance and clearance.
RESET_INFO_KEYS = ("scenario", "infeasible_draws", "goal_distance", "min_clearance")

InfoArrays = Mapping[str, NDArray[Any]]


class InfoLayout:
    """Where each key of a packed info lives: ``entries`` are ``(key, block, row)`` in the info's key order, key
    ``key`` being ``blocks[block][row]`` (an ``(N,)`` row of an ``(R, N)`` block, or ``(N, ...)`` of ``(R, N, ...)``).

    Layouts are compared and hashed by their entries (the hash computed once): the plans of :func:`batch_info` and
    :func:`single_info` are cached per layout."""

    __slots__ = ("entries", "keys", "n_blocks", "_index", "_hash")

    def __init__(self, entries: Sequence[tuple[str, int, int]]) -> None:
        self.entries = tuple((str(key), int(block), int(row)) for key, block, row in entries)
        self.keys = tuple(key for key, _, _ in self.entries)
        if len(set(self.keys)) != len(self.keys):
            raise ValueError(f"entries must name each key once, got {self.keys}")
        self.n_blocks = 1 + max((block for _, block, _ in self.entries), default=-1)
        self._index = {key: (block, row) for key, block, row in self.entries}
        self._hash = hash(self.entries)

    def then(self, other: InfoLayout) -> InfoLayout:
        """This layout's keys, then ``other``'s, whose blocks come after this layout's."""
        return InfoLayout(self.entries + tuple((key, self.n_blocks + block, row) for key, block, row in other.entries))

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        return self is other or (isinstance(other, InfoLayout) and self.entries == other.entries)

    def __repr__(self) -> str:
        return f"InfoLayout({list(self.entries)})"


class PackedInfo(Mapping[str, NDArray[Any]]):
    """A batched info as blocks and their :class:`InfoLayout`; as a mapping, each key's ``(N, ...)`` array (a
    view of its block). The blocks are the caller's: never written into here."""

    __slots__ = ("layout", "blocks")

    def __init__(self, layout: InfoLayout, blocks: Sequence[NDArray[Any]]) -> None:
        if len(blocks) != layout.n_blocks:
            raise ValueError(f"blocks must hold the layout's {layout.n_blocks} blocks, got {len(blocks)}")
        self.layout = layout
        self.blocks = tuple(blocks)

    @classmethod
    def of(cls, arrays: InfoArrays) -> PackedInfo:
        """``arrays`` as a packed info (itself if it is one; else each key its own block of one row)."""
        if isinstance(arrays, PackedInfo):
            return arrays
        return cls(InfoLayout([(key, block, 0) for block, key in enumerate(arrays)]),
                   [value[None] for value in arrays.values()])

    def then(self, layout: InfoLayout, blocks: Sequence[NDArray[Any]]) -> PackedInfo:
        """These keys, then those of ``layout`` over ``blocks`` (:meth:`InfoLayout.then`, cached)."""
        return PackedInfo(_joined(self.layout, layout), self.blocks + tuple(blocks))

    def __getitem__(self, key: str) -> NDArray[Any]:
        block, row = self.layout._index[key]
        return self.blocks[block][row]

    def __iter__(self) -> Iterator[str]:
        return iter(self.layout.keys)

    def __len__(self) -> int:
        return len(self.layout.keys)

    def __contains__(self, key: object) -> bool:
        return key in self.layout._index


#: The episode's entries of every info: the rows of a ``(2, N)`` int64 block (:func:`episode_block`).
EPISODE_INFO = InfoLayout([("scenario", 0, 0), ("infeasible_draws", 0, 1)])
#: The reset info (:func:`reset_info`): the episode block, then the goal distance and the clearance.
RESET_INFO = InfoLayout([*EPISODE_INFO.entries, ("goal_distance", 1, 0), ("min_clearance", 2, 0)])


@lru_cache(maxsize=64)
def _joined(first: InfoLayout, second: InfoLayout) -> InfoLayout:
    return first.then(second)


def _row_span(rows: Sequence[int]) -> tuple[int, int]:
    return min(rows), max(rows) + 1


def episode_block(codes: NDArray[np.int64], rejected: NDArray[np.int64]) -> NDArray[np.int64]:
    """The episodes' entries of every info as one ``(2, N)`` block (:data:`EPISODE_INFO`): scenario codes and the
    draws rejected before each instance."""
    return np.stack([np.asarray(codes, dtype=np.int64), np.asarray(rejected, dtype=np.int64)])


def reset_info(episode: NDArray[np.int64], goal_distance: NDArray[np.float64], min_clearance: NDArray[np.float64]
               ) -> PackedInfo:
    """The reset info (:data:`RESET_INFO_KEYS`) of every sub-env, packed: the episode block, then the starts'
    goal distances and clearances (``(N,)`` each)."""
    return PackedInfo(RESET_INFO, (episode, goal_distance[None], min_clearance[None]))


# -- the single env ---------------------------------------------------------------------------------------------
class _SinglePlan(NamedTuple):
    keys: tuple[str, ...]
    blocks: tuple[tuple[int, tuple[tuple[int, int], ...]], ...]  # per block used: (block, ((position, row), ...))


@lru_cache(maxsize=64)
def _single_plan(layout: InfoLayout) -> _SinglePlan:
    """``layout``'s keys grouped by block, each with its position in the info."""
    by_block: dict[int, list[tuple[int, int]]] = {}
    for position, (_, block, row) in enumerate(layout.entries):
        by_block.setdefault(block, []).append((position, row))
    return _SinglePlan(layout.keys, tuple((block, tuple(items)) for block, items in by_block.items()))


def single_info(arrays: InfoArrays, row: int) -> dict[str, Any]:
    """Row ``row`` of batched info ``arrays`` (a :class:`PackedInfo` or any mapping of ``(N, ...)`` arrays) as a
    single env's info (see the module docstring for the types). The kind of value is decided once per block;
    each key is then one indexing (a NumPy scalar costs the same taken alone or from a converted column)."""
    packed = PackedInfo.of(arrays)
    plan = _single_plan(packed.layout)
    values: list[Any] = [None] * len(plan.keys)
    for block, items in plan.blocks:
        array = packed.blocks[block]
        if array.ndim > 2:  # an array per sub-env: its own copy
            for position, r in items:
                values[position] = array[r, row].copy()
        elif array.dtype.kind == "b":  # 0-d views of one copy: batched as bool, where an np.bool_ is an object
            column = array[:, row:row + 1].copy()
            for position, r in items:
                values[position] = column[r, 0, ...]
        else:  # np.float64 / np.int64 scalar
            for position, r in items:
                values[position] = array[r, row]
    return dict(zip(plan.keys, values, strict=True))


# -- the batched env ---------------------------------------------------------------------------------------------
class _BlockPlan(NamedTuple):
    """What one block of a part contributes to a batched info."""

    block: int  # the part's block
    lo: int  # its rows lo:hi, zeroed where the part's mask is False, are kept copy number ``kept`` (if ``fresh``)
    hi: int
    kept: int
    fresh: tuple[tuple[int, int], ...]  # the keys no earlier part reported: (position, row in the kept copy)
    # The keys an earlier part reported: (kept copy, its rows, this block's rows), rows an int or a slice (keys in
    # step in both, copied by one np.copyto).
    overlap: tuple[tuple[int, int | slice, int | slice], ...]


class _BatchPlan(NamedTuple):
    keys: tuple[str, ...]  # every key, in the order of first report (as successive _add_info calls)
    dict_keys: tuple[str, ...]  # key, _key, key, _key, ...
    parts: tuple[tuple[_BlockPlan, ...], ...]
    # The masks' rows by the parts that report them: (parts, rows), rows a slice or an index array.
    mask_groups: tuple[tuple[tuple[int, ...], slice | NDArray[np.intp]], ...]
    n_kept: int
    fresh: tuple[bool, ...]  # per part: whether it is the first to report some key


def _rows(pairs: list[tuple[int, int]]) -> list[tuple[int | slice, int | slice]]:
    """``(destination row, source row)`` pairs as slices where both step evenly, else one pair per key."""
    pairs = sorted(pairs, key=lambda pair: pair[1])
    if len(pairs) > 1:
        dest, src = [d for d, _ in pairs], [r for _, r in pairs]
        d_step, s_step = dest[1] - dest[0], src[1] - src[0]
        if (d_step > 0 and s_step > 0 and dest == list(range(dest[0], dest[-1] + 1, d_step))
                and src == list(range(src[0], src[-1] + 1, s_step))):
            return [(slice(dest[0], dest[-1] + 1, d_step), slice(src[0], src[-1] + 1, s_step))]
    return list(pairs)


@lru_cache(maxsize=64)
def _batch_plan(layouts: tuple[InfoLayout, ...]) -> _BatchPlan:
    """Where each key of the parts ``layouts`` (in order) comes from and goes to, made once per tuple of layouts."""
    keys: list[str] = []
    location: dict[str, tuple[int, int]] = {}  # key -> (kept copy, row in it)
    parts = []
    members: list[tuple[int, int]] = []
    n_kept = 0
    for part, layout in enumerate(layouts):
        earlier = set(location)  # the keys an earlier part reported
        for key in layout.keys:  # the new keys' positions: in the part's order, after the earlier ones
            if key not in earlier:
                keys.append(key)
        by_block: dict[int, list[tuple[str, int]]] = {}
        for key, block, row in layout.entries:
            by_block.setdefault(block, []).append((key, row))
        blocks = []
        for block, entries in by_block.items():
            fresh_rows = [row for key, row in entries if key not in earlier]
            lo, hi = _row_span(fresh_rows) if fresh_rows else (0, 0)
            kept = n_kept if fresh_rows else -1
            n_kept += bool(fresh_rows)
            fresh, overlap_by_copy = [], {}
            for key, row in entries:
                if key in earlier:
                    copy, dest = location[key]
                    overlap_by_copy.setdefault(copy, []).append((dest, row))
                else:
                    location[key] = (kept, row - lo)
                    fresh.append((keys.index(key), row - lo))
            overlap = tuple((copy, dest, src) for copy, pairs in overlap_by_copy.items() for dest, src in _rows(pairs))
            blocks.append(_BlockPlan(block, lo, hi, kept, tuple(fresh), overlap))
        members.extend((keys.index(key), part) for key in layout.keys)
        parts.append(tuple(blocks))
    reporters: dict[int, list[int]] = {}
    for position, part in members:
        reporters.setdefault(position, []).append(part)
    groups: dict[tuple[int, ...], list[int]] = {}
    for position in range(len(keys)):
        groups.setdefault(tuple(reporters[position]), []).append(position)
    mask_groups = tuple((group, _index(rows)) for group, rows in groups.items())
    dict_keys = tuple(name for key in keys for name in (key, "_" + key))
    fresh = tuple(any(block.fresh for block in blocks) for blocks in parts)
    return _BatchPlan(tuple(keys), dict_keys, tuple(parts), mask_groups, n_kept, fresh)


def _index(rows: list[int]) -> slice | NDArray[np.intp]:
    """``rows`` (ascending) as a slice if they are consecutive, else as an index array."""
    if rows == list(range(rows[0], rows[-1] + 1)):
        return slice(rows[0], rows[-1] + 1)
    return np.array(rows, dtype=np.intp)


def _interleaved(plan: _BatchPlan, values: list[Any], masks: NDArray[np.bool_]) -> dict[str, Any]:
    both: list[Any] = [None] * len(plan.dict_keys)
    both[0::2] = values
    both[1::2] = masks  # its rows: one mask per key, each its own (N,) view
    return dict(zip(plan.dict_keys, both, strict=True))


def batch_info(parts: Sequence[tuple[InfoArrays, NDArray[np.bool_] | None]], num_envs: int) -> dict[str, Any]:
    """Gymnasium's batched info over ``num_envs`` sub-envs where sub-env ``i`` reported, for each part
    ``(arrays, mask)`` with ``mask[i]`` (``None``: every sub-env), row ``i`` of ``arrays`` (later parts over
    earlier ones, as successive ``_add_info`` calls). A key appears iff some sub-env reported it; its value is zeros
    except where reported, its ``_key`` mask says where. The arrays are the caller's only when one part covers every
    sub-env (they must not be written into afterwards; the task's arrays never are).

    ``arrays`` are best a :class:`PackedInfo`: a step in which some sub-env restarted then costs one copy per block
    (its reported columns, zeros elsewhere), one ``np.copyto`` per block of keys a later part reports again, and one
    write per group of masks (the keys the same parts report)."""
    present: list[tuple[PackedInfo, NDArray[np.bool_] | None, int]] = []
    for arrays, mask in parts:
        count = num_envs if mask is None else int(np.count_nonzero(mask))
        if count:
            present.append((PackedInfo.of(arrays), None if count == num_envs else mask, count))
    if not present:
        return {}
    plan = _batch_plan(tuple(packed.layout for packed, _, _ in present))
    if len(present) == 1 and present[0][1] is None:  # the common step: every sub-env reported every key
        packed = present[0][0]
        values = [packed.blocks[block][row] for _, block, row in packed.layout.entries]
        return _interleaved(plan, values, np.ones((len(plan.keys), num_envs), dtype=bool))
    values: list[Any] = [None] * len(plan.keys)
    kept: list[Any] = [None] * plan.n_kept
    part_masks = []
    for (packed, mask, count), blocks, fresh in zip(present, plan.parts, plan.fresh, strict=True):
        # Where most sub-envs reported (a step with a few restarts), a block's copy with the few other columns
        # zeroed (half np.where's time at N = 1024); where few did (final_info), np.where.
        dense = 2 * count >= num_envs
        unreported = np.flatnonzero(~mask) if fresh and dense and mask is not None else None
        if mask is None:
            mask = np.ones(num_envs, dtype=bool)
        part_masks.append(mask)
        for block in blocks:
            array = packed.blocks[block.block]
            where = mask if array.ndim == 2 else mask.reshape((-1,) + (1,) * (array.ndim - 2))  # its columns
            if block.fresh:
                rows = array[block.lo:block.hi]
                if dense:
                    copy = rows.copy()
                    if unreported is not None:
                        copy[:, unreported] = 0
                else:
                    copy = np.where(where, rows, array.dtype.type(0))
                kept[block.kept] = copy
                for position, row in block.fresh:
                    values[position] = copy[row]
            for copy_index, dest, src in block.overlap:
                np.copyto(kept[copy_index][dest], array[src], where=where)
    masks = np.empty((len(plan.keys), num_envs), dtype=bool)
    for group, rows in plan.mask_groups:
        union = part_masks[group[0]]
        for part in group[1:]:
            union = union | part_masks[part]
        masks[rows] = union
    return _interleaved(plan, values, masks)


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
