"""Association (DESIGN.md §4.2): one-to-one equals TUM associate.py's greedy pass, nearest equals
evo's `matching_time_indices`, in exact integer nanoseconds."""

from __future__ import annotations

import numpy as np
import pytest
from evo.core.sync import matching_time_indices

from app.scoring.association import associate
from app.scoring.errors import AssociationError


def tum_associate(ref: list[int], est: list[int], offset: int, max_diff: int) -> list[tuple[int, int]]:
    """TUM RGB-D associate.py (with <= max_diff, as DESIGN.md §4.2 specifies), on integers."""
    candidates = sorted(
        (abs(a - (b + offset)), a, b) for a in ref for b in est if abs(a - (b + offset)) <= max_diff
    )
    free_ref, free_est, matches = set(ref), set(est), []
    for _, a, b in candidates:
        if a in free_ref and b in free_est:
            free_ref.remove(a)
            free_est.remove(b)
            matches.append((a, b))
    return sorted(matches)


def pairs(
    ref: np.ndarray, est: np.ndarray, method: str, max_diff: int, offset: int = 0
) -> list[tuple[int, int]]:
    try:
        m = associate(ref, est, method, max_diff, offset)
    except AssociationError:
        return []
    return list(zip(ref[m.ref_index].tolist(), est[m.est_index].tolist(), strict=True))


@pytest.mark.parametrize("seed", range(40))
def test_one_to_one_equals_tum_associate_on_random_stamps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ref = np.unique(rng.integers(0, 3000, rng.integers(1, 80)))
    est = np.unique(rng.integers(0, 3000, rng.integers(1, 80)))
    max_diff, offset = int(rng.integers(0, 300)), int(rng.integers(-100, 100))
    assert pairs(ref, est, "one-to-one", max_diff, offset) == tum_associate(
        ref.tolist(), est.tolist(), offset, max_diff
    )


def test_one_to_one_equals_tum_associate_on_an_adversarial_chain() -> None:
    # Gaps growing along the sequence: the greedy pass resolves one pair per mutual-best round,
    # which exercises the fallback after the vectorised rounds.
    gaps = np.arange(1, 400)
    stamps = np.concatenate(([0], np.cumsum(gaps)))
    ref, est = stamps[0::2], stamps[1::2]
    expected = tum_associate(ref.tolist(), est.tolist(), 0, 10_000)
    assert pairs(ref, est, "one-to-one", 10_000) == expected
    assert len(expected) == len(est)


def test_one_to_one_tie_goes_to_earlier_reference_then_earlier_estimate() -> None:
    assert pairs(np.array([0, 20]), np.array([10]), "one-to-one", 10) == [(0, 10)]
    assert pairs(np.array([10]), np.array([0, 20]), "one-to-one", 10) == [(10, 0)]


def test_one_to_one_never_reuses_a_pose_but_nearest_does() -> None:
    ref = np.array([0, 100, 200, 300])
    est = np.array([101, 299])
    assert pairs(ref, est, "one-to-one", 150) == [(100, 101), (300, 299)]
    dense_est = np.array([0, 1, 2, 3, 4])
    sparse_ref = np.array([2])
    assert pairs(sparse_ref, dense_est, "nearest", 10) == [(2, 2)]
    # nearest takes each pose of the shorter trajectory: here both est poses pick ref 100
    assert pairs(np.array([0, 100, 1000]), np.array([90, 110]), "nearest", 20) == [(100, 90), (100, 110)]


def test_nearest_exact_tie_goes_to_the_earlier_pose() -> None:
    assert pairs(np.array([100]), np.array([90, 110, 500]), "nearest", 50) == [(100, 90)]
    assert pairs(np.array([90, 110, 500]), np.array([100]), "nearest", 50) == [(90, 100)]


def test_max_diff_is_inclusive_to_the_nanosecond() -> None:
    ref = np.array([1_000_000_000, 2_000_000_000])
    est = ref + 20_000_000
    assert len(pairs(ref, est, "one-to-one", 20_000_000)) == 2
    assert pairs(ref, est, "one-to-one", 19_999_999) == []
    assert len(pairs(ref, est, "nearest", 20_000_000)) == 2
    assert pairs(ref, est, "nearest", 19_999_999) == []


def test_offset_is_added_to_the_estimate() -> None:
    ref = np.array([1000, 2000, 3000])
    est = ref - 500
    assert pairs(ref, est, "one-to-one", 10) == []
    assert pairs(ref, est, "one-to-one", 10, offset=500) == [(1000, 500), (2000, 1500), (3000, 2500)]
    assert pairs(ref, est, "nearest", 10, offset=500) == [(1000, 500), (2000, 1500), (3000, 2500)]


def test_no_match_raises_with_both_time_spans() -> None:
    with pytest.raises(AssociationError, match=r"no estimate pose within 0.01 s.*reference 1.000\.\.2.000 s"):
        associate(np.array([1_000_000_000, 2_000_000_000]), np.array([5_000_000_000]), "nearest", 10_000_000)


@pytest.mark.parametrize("seed", range(30))
def test_nearest_equals_evo_matching_time_indices(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    # stamps on a 1 us grid (the reference 1 ns off it), max_diff off the grid: no exact ties and
    # no boundary case, where evo's float seconds could round either way
    ref = np.unique(rng.integers(0, 5_000, rng.integers(2, 120))) * 1000 + 1
    est = np.unique(rng.integers(0, 5_000, rng.integers(2, 120))) * 1000
    max_diff_ns = int(rng.integers(0, 100)) * 1000 + 500
    offset_ns = int(rng.integers(-50, 50)) * 1000
    second_longer = est.size > ref.size
    short, long = (ref, est) if second_longer else (est, ref)
    off = offset_ns if second_longer else -offset_ns
    evo_short, evo_long = matching_time_indices(short / 1e9, long / 1e9, max_diff_ns / 1e9, off / 1e9)
    evo_ref, evo_est = (evo_short, evo_long) if second_longer else (evo_long, evo_short)
    expected = list(zip(ref[evo_ref].tolist(), est[evo_est].tolist(), strict=True))
    assert pairs(ref, est, "nearest", max_diff_ns, offset_ns) == expected


def test_huge_offset_or_max_diff_is_an_association_error_not_an_overflow() -> None:
    t = np.arange(10, dtype=np.int64) * 100_000_000 + 1_403_636_579_763_555_527
    for kwargs in ({"offset_ns": 10**39}, {"offset_ns": -(10**15) - 1}, {"max_diff_ns": 10**12 + 1}):
        with pytest.raises(AssociationError, match="must be"):
            associate(t, t, **kwargs)  # type: ignore[arg-type]
    # the limits themselves are accepted
    assert len(associate(t, t + 10**15, offset_ns=-(10**15), max_diff_ns=10**12)) == 10


def test_association_indices_are_read_only() -> None:
    t = np.arange(10, dtype=np.int64) * 1000
    match = associate(t, t + 3, max_diff_ns=10)
    for index in (match.ref_index, match.est_index):
        with pytest.raises(ValueError, match="read-only"):
            index[0] = 5
