"""The int8 depth CNN: rebuilt from its stored ranges it is the same module; it stays within its
stated error of fp32 on scene-like depth; ranges of another network are refused."""

from __future__ import annotations

import json

import pytest
import torch

from xbg.model.depth_cnn import DepthCNN
from xbg.model.int8 import calibrate_depth_ranges, int8_depth_cnn, int8_error


def scene_depth(n: int, size: int, seed: int) -> torch.Tensor:
    """(n, 1, size, size) depth in [0, 1] like a head camera's: a floor receding up the image
    and a person-shaped slab nearer, with sensor noise."""
    g = torch.Generator().manual_seed(seed)
    yy, xx = torch.meshgrid(torch.linspace(0, 1, size), torch.linspace(0, 1, size), indexing="ij")
    frames = []
    for _ in range(n):
        centre = 0.3 + 0.4 * torch.rand(1, generator=g)
        person = ((xx - centre).abs() < 0.12) & (yy > 0.2)
        depth = torch.where(person, 0.35 + 0.1 * torch.rand(1, generator=g), 0.3 + 0.6 * yy)
        frames.append((depth + 0.01 * torch.randn(size, size, generator=g)).clamp(0, 1)[None, None])
    return torch.cat(frames)


@pytest.mark.parametrize(("stem", "size"), [("pool", 64), ("unshuffle", 64)])
def test_int8_maps_stay_near_fp32_and_rebuild_identically_from_json_ranges(stem: str, size: int, one_torch_thread: None) -> None:
    torch.manual_seed(0)
    cnn = DepthCNN((8, 8, 16, 16, 16, 32, 32), stem=stem).eval()
    ranges = calibrate_depth_ranges(cnn, scene_depth(16, size, seed=0).split(8))
    assert len(ranges) >= 8 and all(low <= high for low, high in ranges)
    stored = json.loads(json.dumps([list(r) for r in ranges]))  # as a policy file keeps them
    a, b = int8_depth_cnn(cnn, ranges, image_size=size), int8_depth_cnn(cnn, stored, image_size=size)
    test = scene_depth(6, size, seed=1)
    with torch.inference_mode():
        want, got = cnn(test), a(test)
        assert torch.equal(got, b(test))
    assert got.shape == want.shape and got.dtype == torch.float32
    error = int8_error(cnn, a, [test])
    assert 0 < error["rms_rel"] < 0.08 and 0 < error["max_rel"] < 0.1  # measured 0.03-0.05 on such frames
    assert not torch.equal(got, want)


def test_the_error_measure_is_zero_for_the_same_network_and_sees_a_broken_one(one_torch_thread: None) -> None:
    cnn = DepthCNN((4, 4, 4, 4, 4, 4, 8)).eval()
    frames = [scene_depth(2, 64, seed=2)]
    assert int8_error(cnn, cnn, frames) == {"max_rel": 0.0, "rms_rel": 0.0}
    zero = DepthCNN((4, 4, 4, 4, 4, 4, 8)).eval()
    for p in zero.parameters():
        torch.nn.init.zeros_(p)
    assert int8_error(cnn, zero, frames)["rms_rel"] == pytest.approx(1.0)


def test_ranges_of_another_network_are_refused() -> None:
    cnn = DepthCNN((4, 4, 4, 4, 4, 4, 8)).eval()
    ranges = calibrate_depth_ranges(cnn, [scene_depth(2, 64, seed=0)])
    with pytest.raises(ValueError, match="activation ranges, the policy gives"):
        int8_depth_cnn(cnn, ranges[:-1], image_size=64)
    with pytest.raises(ValueError, match="min <= max"):
        int8_depth_cnn(cnn, [(1.0, 0.0), *ranges[1:]], image_size=64)
    with pytest.raises(ValueError, match="at least one frame"):
        calibrate_depth_ranges(cnn, [])
