import numpy as np
from scipy import signal

from xbg.spec.current_filter import CausalLowpass, CurrentFilterConfig


def test_design_matches_reference_sos() -> None:
    # iirfilter(2, Wn=3, fs=100, btype='low', ftype='butter', output='sos'), the authors' filter
    expected = [0.00782021, 0.01564042, 0.00782021, 1.0, -1.73472577, 0.7660066]
    np.testing.assert_allclose(CurrentFilterConfig().sos()[0], expected, atol=1e-8)


def test_streaming_equals_sosfilt_of_whole_recording() -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((1000, 8)).cumsum(axis=0)
    sos = CurrentFilterConfig().sos()
    whole = signal.sosfilt(sos, x, axis=0)
    f = CausalLowpass(8)
    pieces = np.concatenate([f.filter(x[a:b]) for a, b in ((0, 1), (1, 333), (333, 334), (334, 1000))])
    np.testing.assert_allclose(pieces, whole, rtol=0, atol=1e-12)


def test_filter_is_causal_and_passes_dc() -> None:
    x = np.zeros((400, 1))
    x[200:] = 1.0
    y = CausalLowpass(1).filter(x)
    assert np.all(y[:200] == 0.0)  # nothing before the step
    assert abs(y[-1, 0] - 1.0) < 1e-3  # unit DC gain
