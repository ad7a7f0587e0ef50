import numpy as np
import pytest

from xbg.spec.timing import chunk_mix_weights, chunk_mixes

HORIZONS_S = [0.1 * (k + 1) for k in range(10)]


def test_the_named_mixes_weigh_all_steps_or_one() -> None:
    assert chunk_mix_weights("mean", HORIZONS_S) == [1.0] * 10
    assert chunk_mix_weights("shortest", HORIZONS_S) == [1.0] + [0.0] * 9
    assert chunk_mix_weights("longest", HORIZONS_S) == [0.0] * 9 + [1.0]


def test_a_recent_mix_halves_every_s_seconds_of_horizon_and_lies_between_shortest_and_mean() -> None:
    w = np.array(chunk_mix_weights("recent-0.3", HORIZONS_S))
    assert w[0] == 1.0
    np.testing.assert_allclose(w[3::3] / w[:-3:3], 0.5)  # 0.3 s further: half
    np.testing.assert_allclose(chunk_mix_weights("recent-1e-3", HORIZONS_S), [1.0] + [0.0] * 9, atol=1e-12)
    np.testing.assert_allclose(chunk_mix_weights("recent-1e6", HORIZONS_S), [1.0] * 10, rtol=1e-5)


@pytest.mark.parametrize(("mix", "parts"), [("recent-0.5", ("recent-0.5", "recent-0.5")),
                                            ("mean/recent-0.25", ("mean", "recent-0.25")),
                                            ("recent-2/longest", ("recent-2", "longest"))])
def test_recent_mixes_parse_alone_or_in_pairs(mix: str, parts: tuple[str, str]) -> None:
    assert chunk_mixes(mix) == parts


@pytest.mark.parametrize("mix", ["recent-0", "recent--0.1", "recent-nan", "recent-S", "median"])
def test_a_malformed_mix_has_no_weights(mix: str) -> None:
    with pytest.raises(ValueError, match="chunk mix must be"):
        chunk_mix_weights(mix, HORIZONS_S)
