"""One-off conversion of ultralytics' ``yolov8n.pt`` (a pickle) into backbone safetensors.

Needs the optional ``ultralytics`` package, on a machine that has it (it pulls torchvision
and opencv, which this project does not otherwise need). Every later load reads the
safetensors file only (``xbg.model.backbone.load_backbone_weights``).
"""

from __future__ import annotations

import importlib.metadata as metadata
import warnings
from pathlib import Path

import torch

from xbg.dataset.atomic import write_bytes_atomic
from xbg.model.backbone import BackboneConfig, YoloBackbone
from xbg.spec.errors import CheckpointError
from xbg.spec.timing import TIMING

N_BACKBONE_LAYERS = 10


class MissingDependencyError(CheckpointError):
    """An optional dependency needed for this operation is not installed."""


def _import_ultralytics() -> None:
    # ultralytics asks importlib.metadata for torchvision's version at import time; without
    # torchvision (the CPU torch build comes without it) that raises, so answer it.
    original = metadata.version

    def version(name: str) -> str:
        try:
            return original(name)
        except metadata.PackageNotFoundError:
            if name == "torchvision":
                return "0.0.0"
            raise

    metadata.version = version
    try:
        import ultralytics  # noqa: F401
    except ImportError as exc:
        raise MissingDependencyError(
            f"`xbg weights import` needs ultralytics ({exc}); install it on a machine that has it: "
            "pip install --no-deps 'ultralytics<8.4' opencv-python-headless psutil requests"
        ) from None
    finally:
        metadata.version = original


def import_yolov8_weights(pt_path: Path, out_path: Path) -> dict[str, object]:
    """Convert layers 0-9 of an ultralytics detection checkpoint to ``out_path`` (safetensors).

    Returns a report: number of tensors, SPPF activation found, max |diff| between the native
    backbone and ultralytics' own layers on a random 224x224 input.
    """
    from safetensors.torch import save

    pt_path, out_path = Path(pt_path), Path(out_path)
    if not pt_path.is_file():
        raise CheckpointError(f"{pt_path}: not found (the released file is yolov8n.pt from ultralytics' assets)")
    _import_ultralytics()
    warnings.warn(
        f"{pt_path} is a pickle: loading it can run arbitrary code. Only convert files you trust; "
        "the safetensors output is safe to share.",
        stacklevel=2,
    )
    ckpt = torch.load(pt_path, map_location="cpu", weights_only=False)  # trusted file, see warning
    detector = (ckpt.get("ema") or ckpt["model"]) if isinstance(ckpt, dict) else ckpt
    layers = detector.float().eval().model[:N_BACKBONE_LAYERS]
    sppf_act = type(layers[9].cv1.act).__name__ != "Identity"
    state = {f"model.{k}": v.contiguous() for k, v in layers.state_dict().items()}
    native = YoloBackbone(BackboneConfig(sppf_cv1_act=sppf_act)).eval()
    native.load_state_dict(state, strict=True)
    x = torch.rand(2, 3, TIMING.image_size, TIMING.image_size, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        diff = (native(x) - layers(x)).abs().max().item()
    if diff > 1e-4:
        raise CheckpointError(f"{pt_path}: native backbone differs from ultralytics' by {diff:.3g}")
    metadata_out = {"source": pt_path.name, "sppf_cv1_act": str(sppf_act)}
    write_bytes_atomic(out_path, save(state, metadata=metadata_out))
    return {"tensors": len(state), "sppf_cv1_act": sppf_act, "max_abs_diff": diff, "out": str(out_path)}
