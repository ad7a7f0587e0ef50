"""YOLOv8n backbone: ultralytics key layout, strict safetensors loading, freezing semantics."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from safetensors.torch import save_file

from xbg.model.backbone import BackboneConfig, YoloBackbone
from xbg.spec.errors import CheckpointError


def test_parameter_count_keys_and_output_shape() -> None:
    model = YoloBackbone().eval()
    assert sum(p.numel() for p in model.parameters()) == 1_272_656
    keys = set(model.state_dict())
    # The layer indices and block names of ultralytics' DetectionModel('yolov8n.yaml').
    assert {k.split(".")[1] for k in keys} == {str(i) for i in range(10)}
    assert "model.9.cv1.conv.weight" in keys and "model.8.m.0.cv2.bn.running_var" in keys
    with torch.no_grad():
        assert model(torch.rand(1, 3, 224, 224)).shape == (1, 256, 7, 7)


def test_loads_a_saved_state_dict_strictly_and_matches_outputs(tmp_path: Path) -> None:
    torch.manual_seed(1)
    source = YoloBackbone(BackboneConfig(trainable=True))
    # Non-trivial BN statistics so a mismatched load would show in the outputs.
    with torch.no_grad():
        source.train()
        for _ in range(2):
            source(torch.rand(4, 3, 64, 64))
    path = tmp_path / "yolov8n_backbone.safetensors"
    save_file({k: v.contiguous() for k, v in source.state_dict().items()}, str(path))
    loaded = YoloBackbone(BackboneConfig(weights=str(path))).eval()
    source.eval()
    x = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        assert torch.equal(loaded(x), source(x))


def test_missing_weights_file_names_the_import_command(tmp_path: Path) -> None:
    path = tmp_path / "nope.safetensors"
    with pytest.raises(CheckpointError, match="xbg weights import yolov8n.pt"):
        YoloBackbone(BackboneConfig(weights=str(path)))


def test_wrong_keys_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "bad.safetensors"
    save_file({"head.weight": torch.zeros(2)}, str(path))
    with pytest.raises(CheckpointError, match="unexpected keys"):
        YoloBackbone(BackboneConfig(weights=str(path)))


def test_frozen_backbone_stays_in_eval_and_keeps_bn_stats() -> None:
    model = YoloBackbone()
    model.train()
    assert not model.training
    assert not any(p.requires_grad for p in model.parameters())
    before = {k: v.clone() for k, v in model.state_dict().items()}
    model(torch.rand(2, 3, 64, 64))
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())


def test_bn_train_option_reproduces_the_reference_drift() -> None:
    model = YoloBackbone(BackboneConfig(bn="train"))
    model.train()
    assert model.training
    before = model.model[0].bn.running_mean.clone()
    model(torch.rand(2, 3, 64, 64))
    assert not torch.equal(before, model.model[0].bn.running_mean)
    assert not any(p.requires_grad for p in model.parameters())


def test_bn_calibration_makes_a_random_backbone_see() -> None:
    # Textured images: each a random mix of a few smooth patterns, so they differ visibly.
    torch.manual_seed(0)
    yy, xx = torch.meshgrid(torch.linspace(0, 6, 64), torch.linspace(0, 6, 64), indexing="ij")
    patterns = torch.stack([torch.sin(xx), torch.cos(yy), torch.sin(xx + yy), torch.cos(2 * xx - yy)])
    images = (0.5 + 0.12 * torch.einsum("nck,khw->nchw", torch.rand(48, 3, 4), patterns)).clamp(0, 1)
    model = YoloBackbone()
    assert not model.training  # frozen: eval from construction
    spread_before = model(images).std(0).mean().item()
    used = model.calibrate_batchnorm(images.split(16))
    spread_after = model(images).std(0).mean().item()
    assert used == 48 and not model.training
    assert spread_before < 1e-4 < 0.1 < spread_after  # blind before (~1e-9), informative after
    assert torch.equal(model(images), model(images))  # a fixed function again (cacheable)
    assert not any(p.requires_grad for p in model.parameters())
