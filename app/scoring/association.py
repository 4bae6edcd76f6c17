"""Matching estimate poses to reference poses by time (DESIGN.md §4.2).

All arithmetic is on int64 nanoseconds, so a difference equal to `max_diff` is decided exactly.
`offset_ns` is added to the estimate's timestamps before matching.

- `one-to-one` (default): TUM `associate.py` semantics — candidate pairs with |Δt| <= max_diff
  are taken greedily in order of (|Δt|, reference index, estimate index), each pose used at most once.
  Vectorised: rounds of "mutually nearest free" pairs are accepted at once, which is exactly what the
  greedy order accepts (a pair that is the first candidate of both its poses is taken by the greedy
  pass, and removing it changes no other decision); for a pose, its first candidate in greedy order
  is its nearest free partner (ties to the lower index), found by `searchsorted`.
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
from app.scoring.types import IndexArray, IntArray

MAX_OFFSET_NS = 10**15
"""|offset| bound (1e6 s, as `EvaluationOptions`): stamps plus offset stay inside int64."""
MAX_DIFF_NS = 10**12
"""max_diff bound (1e3 s, as `EvaluationOptions`)."""

_MAX_VECTOR_ROUNDS = 64
"""After this many mutual-nearest rounds the (few) remaining poses are matched by the plain pass."""


@dataclass(frozen=True, eq=False)
class Association:
    """Matched pairs, sorted by reference index: `ref_index[k]` goes with `est_index[k]`."""

    ref_index: IndexArray
    est_index: IndexArray

    def __post_init__(self) -> None:
        # results are immutable values: read-only flags, not copies
        self.ref_index.setflags(write=False)
        self.est_index.setflags(write=False)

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
    if not (0 <= max_diff_ns <= MAX_DIFF_NS):
        raise AssociationError(f"max_diff must be in [0, {MAX_DIFF_NS}] ns, got {max_diff_ns} ns")
    if not (abs(offset_ns) <= MAX_OFFSET_NS):
        raise AssociationError(f"offset must be within ±{MAX_OFFSET_NS} ns, got {offset_ns} ns")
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


def _nearest_free(
    query_t: IntArray, target_t: IntArray, max_diff: int
) -> tuple[IndexArray, NDArray[np.bool_]]:
    """For each query stamp the index of the nearest target stamp (a tie goes to the earlier one,
    as (|dt|, index) orders the greedy pass) and whether it is within max_diff."""
    k = np.searchsorted(target_t, query_t, side="left")
    left = np.maximum(k - 1, 0)
    right = np.minimum(k, target_t.size - 1)
    d_left = np.where(k > 0, query_t - target_t[left], np.iinfo(np.int64).max)
    d_right = np.where(k < target_t.size, target_t[right] - query_t, np.iinfo(np.int64).max)
    take_left = d_left <= d_right
    best = np.where(take_left, left, right)
    return best.astype(np.intp), np.where(take_left, d_left, d_right) <= max_diff


def _one_to_one(ref: IntArray, est: IntArray, max_diff: int) -> Association:
    """Greedy one-to-one matching; see the module docstring.

    Rounds work on the poses still free: every free pose finds its nearest free partner (the first
    candidate of that pose in greedy order), and mutual choices are accepted together. No candidate
    list is built, so a round costs two `searchsorted` passes. Poses whose nearest free partner is
    beyond max_diff have no candidate left and drop out.
    """
    empty = np.zeros(0, dtype=np.intp)
    if ref.size == 0 or est.size == 0:
        return Association(empty, empty)
    free_ref = np.arange(ref.size, dtype=np.intp)
    free_est = np.arange(est.size, dtype=np.intp)
    picked_i: list[IndexArray] = []
    picked_j: list[IndexArray] = []
    for _ in range(_MAX_VECTOR_ROUNDS):
        if free_ref.size == 0 or free_est.size == 0:
            break
        ref_t, est_t = ref[free_ref], est[free_est]
        best_of_ref, ref_ok = _nearest_free(ref_t, est_t, max_diff)  # positions in free_est
        best_of_est, est_ok = _nearest_free(est_t, ref_t, max_diff)  # positions in free_ref
        # keep only poses that still have a candidate
        positions = np.flatnonzero(ref_ok)
        mutual = positions[best_of_est[best_of_ref[positions]] == positions]
        mutual = mutual[est_ok[best_of_ref[mutual]]]
        if mutual.size == 0:
            break
        picked_i.append(free_ref[mutual])
        picked_j.append(free_est[best_of_ref[mutual]])
        keep_ref = ref_ok.copy()
        keep_ref[mutual] = False
        keep_est = est_ok.copy()
        keep_est[best_of_ref[mutual]] = False
        free_ref, free_est = free_ref[keep_ref], free_est[keep_est]
    if free_ref.size and free_est.size:
        rest_i, rest_j = _greedy_candidates(ref, est, free_ref, free_est, max_diff)
        picked_i.append(rest_i)
        picked_j.append(rest_j)
    ri = np.concatenate(picked_i) if picked_i else empty
    rj = np.concatenate(picked_j) if picked_j else empty
    order = np.argsort(ri, kind="stable")
    return Association(ri[order].astype(np.intp), rj[order].astype(np.intp))


def _greedy_candidates(
    ref: IntArray, est: IntArray, ref_idx: IndexArray, est_idx: IndexArray, max_diff: int
) -> tuple[IndexArray, IndexArray]:
    """The plain greedy pass over every candidate pair of the given free poses (for what the
    vectorised rounds leave: adversarial chains whose gaps grow along the sequence)."""
    sub_ref, sub_est = ref[ref_idx], est[est_idx]
    lo = np.searchsorted(sub_est, sub_ref - max_diff, side="left")
    hi = np.searchsorted(sub_est, sub_ref + max_diff, side="right")
    counts = hi - lo
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    ci = np.repeat(np.arange(sub_ref.size, dtype=np.intp), counts)
    starts = np.repeat(lo - np.cumsum(counts) + counts, counts)
    cj = (np.arange(total, dtype=np.intp) + starts).astype(np.intp)
    dt = np.abs(sub_ref[ci] - sub_est[cj])
    # candidates are in (reference, estimate) order: a stable sort on |dt| is the greedy order
    order = np.argsort(dt, kind="stable")
    ref_used = np.zeros(sub_ref.size, dtype=bool)
    est_used = np.zeros(sub_est.size, dtype=bool)
    out_i: list[int] = []
    out_j: list[int] = []
    for i, j in zip(ci[order].tolist(), cj[order].tolist(), strict=True):
        if not ref_used[i] and not est_used[j]:
            ref_used[i] = True
            est_used[j] = True
            out_i.append(i)
            out_j.append(j)
    return ref_idx[np.asarray(out_i, dtype=np.intp)], est_idx[np.asarray(out_j, dtype=np.intp)]
