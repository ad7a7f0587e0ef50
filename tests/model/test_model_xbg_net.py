"""XBGNet: exact parameter counts of the paper's three variants, shapes, and the runtime split."""

from __future__ import annotations

import pytest
import torch

from xbg.model.config import ModelConfig, model_preset
from xbg.model.xbg_net import NetOutputs, XBGNet, count_parameters
from xbg.spec.errors import CheckpointError
from xbg.spec.timing import TIMING

PAPER_COUNTS = {  # trainable, frozen: the authors' XBGdv2_2 and its two ablations
    "rgbd": (17_131_512, 1_272_656),
    "rgb": (10_127_384, 1_272_656),
    "depth": (10_708_984, 0),
}


@pytest.mark.parametrize("variant", ["rgbd", "rgb", "depth"])
def test_paper_parameter_counts_and_shapes(variant: str) -> None:
    torch.manual_seed(0)
    model = XBGNet(model_preset("paper", variant=variant)).eval()
    assert count_parameters(model) == PAPER_COUNTS[variant]
    s = TIMING.image_size
    assert model.config.image_size == s
    with torch.no_grad():
        # One window of 2 steps at full size keeps the full network cheap on CPU.
        feats = model.encode_frames(torch.rand(2, 3, s, s), torch.rand(2, 1, s, s), torch.randn(2, 32))
        out = model.temporal(feats.reshape(1, 2, -1))
    assert feats.shape == (2, 1024)
    assert out.shape == (1, 1, 24)  # one window, one horizon (the paper's one output), 24 values


@pytest.mark.parametrize("variant", ["rgbd", "rgb", "depth"])
def test_forward_equals_temporal_of_encode_frames(variant: str) -> None:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small", variant=variant)).eval()
    b, t, s = 2, 5, 96
    rgb, depth, state = torch.rand(b, t, 3, s, s), torch.rand(b, t, 1, s, s), torch.randn(b, t, 32)
    with torch.no_grad():
        out = model(rgb, depth, state)
        split = model.temporal(
            model.encode_frames(rgb.flatten(0, 1), depth.flatten(0, 1), state.flatten(0, 1)).reshape(b, t, -1)
        )
    assert isinstance(out, NetOutputs) and out.chunk.shape == (b, 1, 24) and out.behaviour is None
    assert torch.equal(out.chunk, split) and torch.equal(out.last, split[:, -1])


def test_variants_ignore_the_missing_modality() -> None:
    torch.manual_seed(0)
    rgb_only = XBGNet(model_preset("small", variant="rgb")).eval()
    depth_only = XBGNet(model_preset("small", variant="depth")).eval()
    rgb, depth, state = torch.rand(1, 3, 3, 96, 96), torch.rand(1, 3, 1, 96, 96), torch.randn(1, 3, 32)
    with torch.no_grad():
        assert torch.equal(rgb_only(rgb, None, state).chunk, rgb_only(rgb, depth, state).chunk)
        assert torch.equal(depth_only(None, depth, state).chunk, depth_only(rgb, depth, state).chunk)


@pytest.mark.parametrize("walk_feedback", [True, False])
def test_walk_feedback_decides_whether_the_walking_inputs_matter(walk_feedback: bool) -> None:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small", variant="depth", walk_feedback=walk_feedback)).eval()
    depth, state = torch.rand(1, 3, 1, 96, 96), torch.randn(1, 3, 32)
    other_walk, other_joint = state.clone(), state.clone()
    other_walk[..., -3:] += 5.0
    other_joint[..., -4] += 5.0  # the last joint position, just before the walking goal
    with torch.no_grad():
        base = model(None, depth, state).chunk
        assert torch.equal(base, model(None, depth, other_walk).chunk) is (not walk_feedback)
        assert not torch.equal(base, model(None, depth, other_joint).chunk)


def test_a_chunk_is_k_outputs_whose_last_is_the_lookahead_one() -> None:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small", variant="depth", chunk_steps=10)).eval()
    depth, state = torch.rand(2, 3, 1, 96, 96), torch.randn(2, 3, 32)
    with torch.no_grad():
        out = model(None, depth, state)
    assert out.chunk.shape == (2, 10, 24) and out.last.shape == (2, 24)
    assert torch.equal(out.last, out.chunk[:, -1])
    assert not torch.equal(out.chunk[:, 0], out.chunk[:, -1])  # K separate outputs, not one repeated
    with pytest.raises(ValueError, match="chunk_steps"):
        model_preset("small", chunk_steps=0)


def test_the_behaviour_head_names_each_encoded_frame_from_its_image_features() -> None:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small", variant="depth", behaviour_classes=7)).eval()
    depth, state = torch.rand(2, 3, 1, 96, 96), torch.randn(2, 3, 32)
    with torch.no_grad():
        out = model(None, depth, state)
        frames = model.encode_frames(None, depth.flatten(0, 1), state.flatten(0, 1))
        expected = model.behaviour_head(frames[:, : model.config.hidden])
        moved = model(None, depth, state + 1.0)
    assert out.behaviour is not None and out.behaviour.shape == (6, 7)
    assert torch.equal(out.behaviour, expected)
    # The head reads the fused image features only: another state moves the chunk, not the logits.
    assert torch.equal(moved.behaviour, out.behaviour) and not torch.equal(moved.chunk, out.chunk)


def test_checkpoints_recording_retired_options_load_only_when_they_were_off() -> None:
    obj = model_preset("small").to_json()
    assert ModelConfig.from_json({**obj, "walk_decision": False, "walk_branch": False}) == model_preset("small")
    for retired in ("walk_decision", "walk_branch"):
        with pytest.raises(CheckpointError, match=retired):
            ModelConfig.from_json({**obj, retired: True})
    with pytest.raises(CheckpointError, match="unknown keys"):
        ModelConfig.from_json({**obj, "walk_head": 1})


def test_old_configs_without_walk_feedback_load_as_the_paper_fed_it_back() -> None:
    obj = model_preset("small").to_json()
    del obj["walk_feedback"]
    assert ModelConfig.from_json(obj).walk_feedback is True


def test_precomputed_rgb_features_give_the_same_output() -> None:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small")).eval()
    rgb, depth, state = torch.rand(2, 3, 3, 96, 96), torch.rand(2, 3, 1, 96, 96), torch.randn(2, 3, 32)
    with torch.no_grad():
        feats = model.rgb_features(rgb.flatten(0, 1)).reshape(2, 3, 256, 3, 3)
        assert torch.allclose(model(None, depth, state, rgb_features=feats).chunk, model(rgb, depth, state).chunk,
                              atol=1e-6)


def test_small_preset_fusion_kernel_is_the_map_size() -> None:
    config = model_preset("small")
    assert config.image_size == 96 and config.map_size == 3
    assert XBGNet(config).fusion.kernel_size == (3, 3)


@pytest.mark.parametrize("channels_last", [False, True])
def test_fusion_is_its_convolution_over_the_whole_map(channels_last: bool) -> None:
    """The fusion convolution computed as one matrix product gives the convolution's values,
    in either memory layout; maps of another size are refused rather than fused to a wider vector."""
    torch.manual_seed(0)
    model = XBGNet(model_preset("small")).eval().set_channels_last(channels_last)
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    maps = (torch.randn(4, model.fusion.in_channels, 3, 3) * 3).contiguous(memory_format=fmt)
    with torch.no_grad():
        as_conv = torch.relu(torch.nn.functional.conv2d(maps, model.fusion.weight, model.fusion.bias)).flatten(1)
        fused = torch.relu(model.fusion(maps))
    assert fused.shape == (4, model.config.hidden)
    assert (as_conv > 0).float().mean() > 0.2  # the ReLU leaves a real comparison
    torch.testing.assert_close(fused, as_conv, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match=r"image maps of \(4, 4\) where the fusion kernel is \(3, 3\)"):
        model.fusion(torch.randn(1, model.fusion.in_channels, 4, 4))


def test_config_json_round_trip() -> None:
    config = model_preset("small", variant="rgb")
    assert ModelConfig.from_json(config.to_json()) == config


def test_image_size_must_be_a_multiple_of_32() -> None:
    with pytest.raises(ValueError, match="multiple of 32"):
        ModelConfig(image_size=100)


def test_frame_index_gradients_are_bitwise_reproducible() -> None:
    """Windows sharing frames accumulate their gradients in one fixed order: the same batch
    gives the same bits every time (advanced indexing's backward, a parallel scatter-add
    on CPU, did not, and two trainings of the same data and seed drifted apart)."""
    torch.set_num_threads(2)  # the scatter-add's race needs two threads (the fixture restores the count)
    torch.manual_seed(0)
    model = XBGNet(ModelConfig(preset="custom", variant="depth", image_size=32, hidden=128,
                               depth_channels=(4, 4, 4, 4, 4, 4, 8), drop_rate=0.0))  # fmt: skip
    n, windows, steps = 200, 64, 16
    depth, state = torch.rand(n, 1, 32, 32), torch.randn(n, 32)
    index = torch.randint(0, n, (windows, steps), generator=torch.Generator().manual_seed(1))
    grads = []
    for _ in range(5):
        model.zero_grad()
        model(None, depth, state, frame_index=index).chunk.square().sum().backward()
        grads.append({k: p.grad.clone() for k, p in model.named_parameters() if p.grad is not None})
    differ = [k for k in grads[0] if not all(torch.equal(grads[0][k], g[k]) for g in grads[1:])]
    assert not differ, f"gradients changed between identical backward passes: {differ}"


@pytest.mark.parametrize("variant", ["rgbd", "rgb", "depth"])
def test_frame_index_forward_equals_repeated_frames_with_gradients(variant: str) -> None:
    # 3 windows of 4 steps over 6 distinct frames: window w reads frames w..w+3.
    torch.manual_seed(0)
    model = XBGNet(ModelConfig(preset="custom", variant=variant, image_size=64, hidden=16,
                               depth_channels=(4, 4, 4, 8, 8, 8, 8), drop_rate=0.0))  # fmt: skip
    rgb, depth, state = torch.rand(6, 3, 64, 64), torch.rand(6, 1, 64, 64), torch.randn(6, 32)
    index = torch.arange(4)[None] + torch.arange(3)[:, None]
    shared = model(rgb, depth, state, frame_index=index).chunk
    shared.square().sum().backward()
    grads = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    model.zero_grad()
    repeated = model(rgb[index], depth[index], state[index]).chunk
    repeated.square().sum().backward()
    assert torch.allclose(shared, repeated, atol=1e-6)
    assert grads and all(torch.allclose(grads[n], p.grad, atol=1e-5, rtol=1e-4) for n, p in model.named_parameters() if n in grads)
