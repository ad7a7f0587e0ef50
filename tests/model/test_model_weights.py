"""``xbg weights import``: clear error without ultralytics; conversion of a detection checkpoint."""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest
import torch

from xbg.model.backbone import BackboneConfig, YoloBackbone
from xbg.model.weights import MissingDependencyError, import_yolov8_weights
from xbg.spec.errors import CheckpointError


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is not None, reason="ultralytics is installed")
def test_missing_ultralytics_is_a_clear_error(tmp_path: Path) -> None:
    pt = tmp_path / "yolov8n.pt"
    pt.write_bytes(b"not read")
    with pytest.raises(MissingDependencyError, match="needs ultralytics"):
        import_yolov8_weights(pt, tmp_path / "out.safetensors")
    assert not (tmp_path / "out.safetensors").exists()


def test_missing_input_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="yolov8n.pt"):
        import_yolov8_weights(tmp_path / "yolov8n.pt", tmp_path / "out.safetensors")


class FakeDetectionModel(torch.nn.Module):
    """Stands in for ultralytics' DetectionModel: ``.model`` holds layers 0-9 and a head."""

    def __init__(self, *, sppf_act: bool) -> None:
        super().__init__()
        layers = list(YoloBackbone(BackboneConfig(sppf_cv1_act=sppf_act)).model)
        self.model = torch.nn.Sequential(*layers, torch.nn.Conv2d(256, 8, 1))


@pytest.mark.parametrize("sppf_act", [True, False])
def test_conversion_of_a_detection_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, sppf_act: bool) -> None:
    # A stand-in ``ultralytics`` module: the conversion only needs it importable (the
    # pickled classes here come from this test module).
    monkeypatch.setitem(sys.modules, "ultralytics", types.ModuleType("ultralytics"))
    torch.manual_seed(0)
    detector = FakeDetectionModel(sppf_act=sppf_act)
    with torch.no_grad():
        for m in detector.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.1, 0.1)
    pt = tmp_path / "yolov8n.pt"
    torch.save({"model": detector, "ema": None}, pt)
    out = tmp_path / "backbone.safetensors"
    with pytest.warns(UserWarning, match="pickle"):
        report = import_yolov8_weights(pt, out)
    assert report["tensors"] == len(YoloBackbone().state_dict()) and report["sppf_cv1_act"] is sppf_act
    assert float(report["max_abs_diff"]) < 1e-6  # type: ignore[arg-type]
    native = YoloBackbone(BackboneConfig(weights=str(out), sppf_cv1_act=sppf_act)).eval()
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.allclose(native(x), detector.eval().model[:10](x), atol=1e-6)
