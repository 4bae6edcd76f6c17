"""Matching estimate poses to reference poses by time (DESIGN.md §4.2).

All arithmetic is on int64 nanoseconds, so a difference equal to `max_diff` is decided exactly.
`offset_ns` is added to the estimate's timestamps before matching.

- `one-to-one` (default): TUM `associate.py` semantics — candidate pairs with |Δt| <= max_diff
  are taken greedily in order of (|Δt|, reference index, estimate index), each pose used at most once.
  Vectorised: candidates come from `searchsorted`; rounds of "mutually best" pairs are accepted at
  once, which is exactly what the greedy order would accept (a pair that is the smallest candidate of
  both its poses is taken by the greedy pass, and removing it changes no earlier decision).
- `nearest`: evo's `associate_trajectories` — every pose of the trajectory with fewer poses (the
  estimate on a tie) takes the nearest pose of the other within max_diff (inclusive; an exact tie
  goes to the earlier pose); poses of the longer one may be used more than once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.scoring.errors import AssociationError
from app.scoring.options import AssociationMethod
from app.scoring.trajectory import IntArray

IndexArray = NDArray[np.intp]

_MAX_VECTOR_ROUNDS = 64
"""After this many mutual-best rounds the (few) remaining candidates are resolved in order."""


@dataclass(frozen=True, eq=False)
class Association:
    """Matched pairs, sorted by reference index: `ref_index[k]` goes with `est_index[k]`."""

    ref_index: IndexArray
    est_index: IndexArray

    def __len__(self) -> int:
        return int(self.ref_index.shape[0])


def seconds_to_ns(seconds: float) -> int:
    """Seconds -> int ns, rounded to the nearest nanosecond (options are given in seconds)."""
    return round(seconds * 1e9)


def associate(
    ref_t_ns: IntArray,
    est_t_ns: IntArray,
    method: AssociationMethod | str = AssociationMethod.ONE_TO_ONE,
    max_diff_ns: int = 20_000_000,
    offset_ns: int = 0,
) -> Association:
    """Match by timestamps; both inputs strictly increasing int64 ns. Raises AssociationError if empty."""
    method = AssociationMethod(method)
    if max_diff_ns < 0:
        raise AssociationError(f"max_diff must be >= 0, got {max_diff_ns} ns")
    ref = np.asarray(ref_t_ns, dtype=np.int64)
    est = np.asarray(est_t_ns, dtype=np.int64) + np.int64(offset_ns)
    if method is AssociationMethod.NEAREST:
        result = _nearest(ref, est, max_diff_ns)
    else:
        result = _one_to_one(ref, est, max_diff_ns)
    if len(result) == 0:
        raise AssociationError(
            f"no estimate pose within {max_diff_ns / 1e9:g} s of a reference pose "
            f"(offset {offset_ns / 1e9:g} s; reference {_span(ref)}, estimate {_span(est)})"
        )
    return result


def _span(t: IntArray) -> str:
    if t.size == 0:
        return "empty"
    return f"{t[0] / 1e9:.3f}..{t[-1] / 1e9:.3f} s"


def _nearest_indices(short: IntArray, long: IntArray, max_diff: int) -> tuple[IndexArray, IndexArray]:
    """evo's `matching_time_indices` on sorted stamps, vectorised and in exact integers."""
    if short.size == 0 or long.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    in_range = (short >= long[0] - max_diff) & (short <= long[-1] + max_diff)
    idx = np.searchsorted(long, short, side="right")
    idx = np.minimum(idx, long.size - 1)
    diff_ub = long[idx] - short
    has_lb = idx > 0
    diff_lb = np.where(has_lb, short - long[np.maximum(idx - 1, 0)], np.iinfo(np.int64).max)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & has_lb & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    keep = in_range & (take_ub | take_lb)
    best = np.where(take_ub, idx, idx - 1)
    return np.flatnonzero(keep), best[keep].astype(np.intp)


def _nearest(ref: IntArray, est: IntArray, max_diff: int) -> Association:
    if est.size > ref.size:
        ref_idx, est_idx = _nearest_indices(ref, est, max_diff)
    else:
        est_idx, ref_idx = _nearest_indices(est, ref, max_diff)
    return Association(ref_idx.astype(np.intp), est_idx.astype(np.intp))


def _one_to_one(ref: IntArray, est: IntArray, max_diff: int) -> Association:
    empty = np.zeros(0, dtype=np.intp)
    if ref.size == 0 or est.size == 0:
        return Association(empty, empty)
    lo = np.searchsorted(est, ref - max_diff, side="left")
    hi = np.searchsorted(est, ref + max_diff, side="right")
    counts = hi - lo
    total = int(counts.sum())
    if total == 0:
        return Association(empty, empty)
    ci = np.repeat(np.arange(ref.size, dtype=np.intp), counts)
    # est index of each candidate: lo[i] + 0..counts[i]-1
    starts = np.repeat(lo - np.cumsum(counts) + counts, counts)
    cj = (np.arange(total, dtype=np.intp) + starts).astype(np.intp)
    dt = np.abs(ref[ci] - est[cj])
    # Candidates are generated in (reference, estimate) order, so a stable sort on |dt| gives the
    # greedy order: |dt|, then reference index, then estimate index.
    order = np.argsort(dt, kind="stable")
    ci, cj = ci[order], cj[order]

    ref_used = np.zeros(ref.size, dtype=bool)
    est_used = np.zeros(est.size, dtype=bool)
    picked_i: list[IndexArray] = []
    picked_j: list[IndexArray] = []
    for _ in range(_MAX_VECTOR_ROUNDS):
        if ci.size == 0:
            break
        # A live candidate is taken when it comes first (in greedy order) for both of its poses.
        rank = np.arange(ci.size, dtype=np.intp)
        best_i = np.full(ref.size, ci.size, dtype=np.intp)
        best_j = np.full(est.size, ci.size, dtype=np.intp)
        np.minimum.at(best_i, ci, rank)
        np.minimum.at(best_j, cj, rank)
        mutual = (best_i[ci] == rank) & (best_j[cj] == rank)
        picked_i.append(ci[mutual])
        picked_j.append(cj[mutual])
        ref_used[ci[mutual]] = True
        est_used[cj[mutual]] = True
        live = ~(ref_used[ci] | est_used[cj])
        ci, cj = ci[live], cj[live]
    if ci.size:
        # Adversarial chains (gaps growing along the sequence) resolve one pair per round; finish
        # the remainder with the plain greedy pass, which gives the same answer.
        for i, j in zip(ci.tolist(), cj.tolist(), strict=True):
            if not ref_used[i] and not est_used[j]:
                ref_used[i] = True
                est_used[j] = True
                picked_i.append(np.array([i], dtype=np.intp))
                picked_j.append(np.array([j], dtype=np.intp))
    ri = np.concatenate(picked_i) if picked_i else empty
    rj = np.concatenate(picked_j) if picked_j else empty
    order = np.argsort(ri, kind="stable")
    return Association(ri[order].astype(np.intp), rj[order].astype(np.intp))
