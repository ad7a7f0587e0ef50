"""Batch preparation (uint8 -> [0, 1], resize on the device) and the output groups."""

from __future__ import annotations

import torch

from xbg.spec.robot import ERGOCUB
from xbg.train.batch import distinct_frames, to_model_inputs
from xbg.train.groups import output_groups


def _batch(size: int) -> dict[str, torch.Tensor]:
    return {
        "rgb": torch.full((2, 3, 3, size, size), 255, dtype=torch.uint8),
        "depth": torch.full((2, 3, 1, size, size), 0.5),
        "state": torch.zeros(2, 3, 32), "target": torch.zeros(2, 1, 24),
        "frames": torch.zeros(2, 3, dtype=torch.int64), "behaviour": torch.zeros(2, 3, dtype=torch.int64),
        "episode": torch.zeros(2, dtype=torch.int64),
    }  # fmt: skip


def test_same_size_is_only_converted() -> None:
    out = to_model_inputs(_batch(32), device=torch.device("cpu"), image_size=32)
    assert out["rgb"].dtype == torch.float32 and torch.all(out["rgb"] == 1.0)
    assert torch.equal(out["depth"], _batch(32)["depth"])


def test_other_size_is_resized_keeping_values() -> None:
    out = to_model_inputs(_batch(32), device=torch.device("cpu"), image_size=64)
    assert out["rgb"].shape == (2, 3, 3, 64, 64) and out["depth"].shape == (2, 3, 1, 64, 64)
    # A constant image stays constant through an antialiased bilinear resize.
    assert torch.allclose(out["rgb"], torch.ones(1)) and torch.allclose(out["depth"], torch.full((1,), 0.5))


def test_output_groups_partition_the_targets() -> None:
    groups = output_groups(ERGOCUB)
    assert {k: len(v) for k, v in groups.items()} == {"arms": 14, "head_torso": 7, "walk": 3}
    assert sorted(i for idx in groups.values() for i in idx) == list(range(ERGOCUB.target_dim))
    assert all(ERGOCUB.target_names[i].startswith("walk/") for i in groups["walk"])


def test_distinct_frames_encode_each_frame_once_and_rebuild_the_batch() -> None:
    # Windows 0, 1 of episode 0 overlap in 2 of 3 frames; window 2 (episode 1) repeats their
    # frame numbers but is another episode, so nothing is shared with it.
    frames = torch.tensor([[0, 1, 2], [1, 2, 3], [0, 1, 2]])
    episode = torch.tensor([0, 0, 1])
    state = (10 * episode[:, None, None] + frames[..., None]).float().expand(3, 3, 32).clone()
    batch = {**_batch(8), "frames": frames, "episode": episode, "state": state,
             "rgb": state[..., :1, None, None].expand(3, 3, 3, 8, 8).to(torch.uint8),
             "behaviour": frames % 2, "target": torch.arange(3.0)[:, None, None].expand(3, 1, 24)}  # fmt: skip
    batch["depth"] = torch.zeros(3, 3, 1, 8, 8)
    distinct, index = distinct_frames(batch)
    assert distinct["state"].shape == (7, 1, 32) and index.shape == (3, 3)
    for key in ("rgb", "state", "behaviour"):
        assert torch.equal(distinct[key][:, 0][index], batch[key])
    assert torch.equal(distinct["frames"][:, 0][index], frames)
    assert torch.equal(distinct["episode"][index], episode[:, None].expand(3, 3))
    assert torch.equal(distinct["target"], batch["target"])


def test_state_noise_adds_one_gaussian_draw_per_distinct_frame() -> None:
    """Windows 0 and 1 share frames 1 and 2: the noise is drawn once per distinct frame, so
    the batch equals the same distinct frames with that draw added to their states."""
    from xbg.model.config import ModelConfig
    from xbg.model.xbg_net import XBGNet
    from xbg.train.batch import predict_batch

    torch.manual_seed(0)
    model = XBGNet(ModelConfig(preset="custom", variant="depth", image_size=32, hidden=8,
                               depth_channels=(2, 2, 2, 2, 2, 2, 4), drop_rate=0.0)).eval()  # fmt: skip
    batch = {**_batch(32), "state": torch.randn(2, 3, 32), "frames": torch.tensor([[0, 1, 2], [1, 2, 3]])}
    distinct, index = distinct_frames(batch)
    noise = torch.randn(distinct["state"].shape, generator=torch.Generator().manual_seed(3)) * 0.2
    cpu = torch.device("cpu")
    with torch.no_grad():
        noisy = predict_batch(model, batch, device=cpu, state_noise=0.2, generator=torch.Generator().manual_seed(3)).pred
        by_hand = predict_batch(model, {**distinct, "state": distinct["state"] + noise, "frame_index": index}, device=cpu).pred
        clean = predict_batch(model, batch, device=cpu).pred
    assert distinct["state"].shape[0] == 4
    torch.testing.assert_close(noisy, by_hand)
    assert not torch.allclose(noisy, clean, atol=1e-4)


def test_behaviour_loss_is_the_cross_entropy_of_the_known_frames() -> None:
    from xbg.model.config import ModelConfig
    from xbg.model.xbg_net import XBGNet
    from xbg.train.batch import predict_batch
    from xbg.train.loss import behaviour_loss

    torch.manual_seed(0)
    model = XBGNet(ModelConfig(preset="custom", variant="depth", image_size=32, hidden=8, behaviour_classes=7,
                               depth_channels=(2, 2, 2, 2, 2, 2, 4), drop_rate=0.0)).eval()  # fmt: skip
    batch = {**_batch(32), "state": torch.randn(2, 3, 32), "frames": torch.tensor([[0, 1, 2], [1, 2, 3]]),
             "behaviour": torch.tensor([[4, 4, -1], [4, -1, 2]])}  # frame 2 unknown  # fmt: skip
    batch["depth"] = torch.rand(2, 3, 1, 32, 32)
    batch["depth"][1, :2] = batch["depth"][0, 1:]  # frames 1 and 2 are shared by both windows
    batch["state"][1, :2] = batch["state"][0, 1:]
    with torch.no_grad():
        out = predict_batch(model, batch, device=torch.device("cpu"))
        # The known frames 0, 1 and 3, each encoded on its own; the head reads the fused image part.
        depth = torch.stack([batch["depth"][0, 0], batch["depth"][0, 1], batch["depth"][1, 2]])
        state = torch.stack([batch["state"][0, 0], batch["state"][0, 1], batch["state"][1, 2]])
        logits = model.behaviour_head(model.encode_frames(None, depth, state)[:, :8])
        expected = torch.nn.functional.cross_entropy(logits, torch.tensor([4, 4, 2]))
    assert out.logits is not None and out.logits.shape == (4, 7) and out.labels.tolist() == [4, 4, -1, 2]
    assert torch.allclose(behaviour_loss(out.logits, out.labels), expected, atol=1e-6)
    unknown = torch.full((4,), -1)
    assert behaviour_loss(out.logits, unknown) == 0.0
