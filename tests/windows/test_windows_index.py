from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xbg.windows.index import grouped_order, target_frame, window_frames, window_index


def brute_force(segments: list[np.ndarray], steps: int, stride: int, lookahead: int) -> set[tuple[int, int]]:
    out = set()
    for e, seg in enumerate(segments):
        for last in range(len(seg)):
            span = list(window_frames(last, steps=steps, stride=stride)) + [
                int(target_frame(last, stride=stride, lookahead=lookahead))
            ]
            if min(span) >= 0 and max(span) < len(seg) and len({int(seg[k]) for k in span}) == 1:
                # every frame between first and target is in the same segment too
                if len(set(seg[min(span) : max(span) + 1].tolist())) == 1:
                    out.add((e, last))
    return out


segments_strategy = st.lists(
    st.lists(st.integers(0, 3), min_size=0, max_size=90).map(lambda xs: np.cumsum(np.asarray(xs, int) == 0).astype(np.int32) if xs else np.zeros(0, np.int32)),
    min_size=1,
    max_size=4,
)


@settings(max_examples=200, deadline=None)
@given(segments=segments_strategy, steps=st.integers(1, 6), stride=st.integers(1, 4), lookahead=st.integers(0, 5))
def test_index_equals_brute_force_and_never_crosses(segments, steps, stride, lookahead) -> None:
    idx = window_index(segments, steps=steps, stride=stride, lookahead=lookahead)
    assert idx.dtype == np.int64 and idx.shape[1] == 2
    assert {tuple(map(int, r)) for r in idx} == brute_force(segments, steps, stride, lookahead)
    assert len({tuple(r) for r in idx.tolist()}) == len(idx)  # no duplicates
    for e, last in idx:
        seg = segments[e]
        first = last - stride * (steps - 1)
        tgt = last + stride * lookahead
        assert 0 <= first and tgt < len(seg) and seg[first] == seg[tgt]


@settings(max_examples=200, deadline=None)
@given(segments=segments_strategy, steps=st.integers(1, 6), stride=st.integers(1, 4), lookahead=st.integers(0, 5),
       seed=st.integers(0, 2**16))  # fmt: skip
def test_a_labelled_episode_gives_exactly_the_windows_ending_at_its_labelled_frames(
    segments, steps, stride, lookahead, seed
) -> None:
    rng = np.random.default_rng(seed)
    labelled = [None if rng.random() < 0.3 else rng.random(len(s)) < 0.4 for s in segments]
    idx = window_index(segments, steps=steps, stride=stride, lookahead=lookahead, labelled=labelled)
    # Episodes without labels: as before. Labelled ones: the inputs in one segment, no target frame needed.
    no_future = brute_force(segments, steps, stride, 0)
    expected = {(e, last) for e, last in brute_force(segments, steps, stride, lookahead) if labelled[e] is None}
    expected |= {(e, last) for e, last in no_future if labelled[e] is not None and labelled[e][last]}
    assert {tuple(map(int, r)) for r in idx} == expected
    assert np.array_equal(window_index(segments, steps=steps, stride=stride, lookahead=lookahead, labelled=[None] * len(segments)),
                          window_index(segments, steps=steps, stride=stride, lookahead=lookahead))  # fmt: skip


def test_labelled_flags_must_match_the_episode() -> None:
    with pytest.raises(ValueError, match="labelled flags"):
        window_index([np.zeros(10, np.int32)], steps=2, stride=1, lookahead=1, labelled=[np.ones(9, bool)])


def test_reference_geometry_counts() -> None:
    # One 10 s segment at 30 Hz: lasts from 45 to 300-1-30 -> 225 windows, all 3 phases.
    idx = window_index([np.zeros(300, np.int32)], steps=16, stride=3, lookahead=10)
    assert len(idx) == 300 - 45 - 30 and idx[0, 1] == 45 and idx[-1, 1] == 269
    assert {int(v) % 3 for v in idx[:, 1]} == {0, 1, 2}
    frames = window_frames(45, steps=16, stride=3)
    assert frames[0] == 0 and frames[-1] == 45 and np.all(np.diff(frames) == 3)
    assert target_frame(45, stride=3, lookahead=10) == 75


def test_gap_splits_windows() -> None:
    seg = np.array([0] * 100 + [1] * 100, np.int32)
    idx = window_index([seg], steps=16, stride=3, lookahead=10)
    assert len(idx) == 2 * (100 - 45 - 30)
    assert not np.any((idx[:, 1] - 45 < 100) & (idx[:, 1] + 30 >= 100))


def test_too_short_episode_has_no_window_and_bad_args_raise() -> None:
    assert len(window_index([np.zeros(75, np.int32)], steps=16, stride=3, lookahead=10)) == 0
    assert len(window_index([np.zeros(76, np.int32)], steps=16, stride=3, lookahead=10)) == 1
    with pytest.raises(ValueError):
        window_index([np.zeros(10)], steps=0, stride=3, lookahead=1)
    with pytest.raises(ValueError, match="non-decreasing"):
        window_index([np.array([1, 0])], steps=1, stride=1, lookahead=0)


@settings(max_examples=100, deadline=None)
@given(segments=segments_strategy, group=st.integers(1, 9), stride=st.integers(1, 4), seed=st.integers(0, 2**16))
def test_grouped_order_is_a_permutation(segments, group, stride, seed) -> None:
    idx = window_index(segments, steps=3, stride=stride, lookahead=1)
    order = grouped_order(idx, group=group, stride=stride, rng=np.random.default_rng(seed))
    assert order.dtype == np.int64 and sorted(order.tolist()) == list(range(len(idx)))


def test_grouped_order_has_the_fewest_runs_and_depends_only_on_the_seed() -> None:
    idx = window_index([np.zeros(200, np.int32), np.zeros(120, np.int32)], steps=16, stride=3, lookahead=10)
    a = grouped_order(idx, group=8, stride=3, rng=np.random.default_rng(1))
    assert np.array_equal(a, grouped_order(idx, group=8, stride=3, rng=np.random.default_rng(1)))
    assert not np.array_equal(a, grouped_order(idx, group=8, stride=3, rng=np.random.default_rng(2)))
    rows = idx[a]
    cont = (rows[1:, 0] == rows[:-1, 0]) & (rows[1:, 1] - rows[:-1, 1] == 3)
    # 125 and 45 windows, ~42 and 15 per phase: ceil(n / 8) runs per (episode, phase).
    per_phase = [int(np.sum((idx[:, 0] == e) & (idx[:, 1] % 3 == p))) for e in (0, 1) for p in range(3)]
    expected_runs = sum(-(-n // 8) for n in per_phase)
    assert int(np.sum(~cont)) + 1 <= expected_runs  # two runs may abut by chance and look like one
    assert int(np.sum(~cont)) + 1 >= expected_runs - 6
