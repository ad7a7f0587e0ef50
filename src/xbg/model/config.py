"""Network configuration and the two presets: ``paper`` (the authors' XBGdv2_2) and ``small``.

``small`` is NOT the paper's network: a CPU quick-start with 96x96 images, a narrower depth
CNN with the unshuffle stem (``DepthCNN``) and width 128. At 96x96 the maps are 3x3, so the
fusion convolution's kernel is the map size (3) rather than 7; in every preset
``fusion_kernel = image_size // 32``, which collapses the map to 1x1 exactly as the paper's
7x7 kernel does at 224x224.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from xbg.model.backbone import BACKBONE_STRIDE, BackboneConfig
from xbg.model.depth_cnn import PAPER_DEPTH_CHANNELS, pools_after
from xbg.spec.errors import CheckpointError
from xbg.spec.timing import TIMING

Variant = Literal["rgbd", "rgb", "depth"]
WALK_INPUTS = 3  # the state vector ends with the 3 walking-goal values (RobotSpec.state_names)
WALK_OUTPUTS = 3  # and so does the target (RobotSpec.target_names)
VARIANTS: tuple[str, ...] = ("rgbd", "rgb", "depth")
RETIRED: dict[str, Any] = {"walk_decision": False, "walk_branch": False}
"""Settings removed after the experiments of tag ``experiments-2026-12-23``, at the value every
network then had unless asked otherwise: a checkpoint that records one at this value loads, one
trained with the option on is refused (that tag's code runs it)."""


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """Every hyper-parameter of ``XBGNet``.

    Args:
        variant: "rgbd" (paper), "rgb" (no depth branch) or "depth" (no YOLO backbone).
        preset: label of the preset this came from ("paper", "small" or "custom").
        image_size: square input size in px, a multiple of 32.
        state_dim: proprioceptive features per step (32).
        target_dim: outputs (24: 21 joint positions + 3 walking values, z-scored).
        hidden: width of the proprio MLP, the fusion conv output, the LSTM and the head (512).
        depth_channels: the 7 conv widths of the depth CNN.
        depth_stem: "pool" (the reference: two full-resolution convs, then a pool) or
            "unshuffle" (2x2 pixel blocks folded into channels first; ``DepthCNN``).
        drop_rate: dropout before the LSTM and before the head (0.15).
        backbone: YOLOv8n initialisation and freezing.
        walk_feedback: whether the proprio MLP sees the walking goal (the last
            ``WALK_INPUTS`` state features). The paper feeds it back (True). Training reads
            the operator's smooth goal, but at run time it is the policy's own post-dead-band
            output (0 or >= 20 % of full scale), so the goal that never left the dead-band
            keeps predicting itself. False replaces it by 0 (its z-scored mean), in training
            and at run time alike.
        behaviour_classes: 0 (the paper), or the number of behaviour ids: adds a linear
            head on each frame's fused image features that training can teach to name the
            behaviour (``TrainConfig.behaviour_weight``); never used at run time.
        chunk_steps: 1 (the paper): one output, the state ``lookahead`` window steps after the
            newest frame; K > 1: the K states ``lookahead - K + 1 ... lookahead`` steps after it
            (0.1 s apart), an action chunk as in ACT, trained on all K. The runner then sends,
            at each tick, the mean of the predictions meant for that moment made by the last K
            windows (``xbg.runtime.runner``): the newest window's nearest horizon answers 0.1 s
            after what it saw, where the 1 s output answers a second after.
    """

    variant: Variant = "rgbd"
    preset: str = "paper"
    image_size: int = TIMING.image_size
    state_dim: int = 32
    target_dim: int = 24
    hidden: int = 512
    depth_channels: tuple[int, ...] = PAPER_DEPTH_CHANNELS
    depth_stem: str = "pool"
    drop_rate: float = 0.15
    backbone: BackboneConfig = BackboneConfig()
    walk_feedback: bool = True
    behaviour_classes: int = 0
    chunk_steps: int = 1

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.image_size % BACKBONE_STRIDE or self.image_size < BACKBONE_STRIDE:
            raise ValueError(f"image_size must be a positive multiple of 32, got {self.image_size}")
        pools_after(self.depth_stem)  # raises on an unknown stem
        if self.chunk_steps < 1:
            raise ValueError(f"chunk_steps must be >= 1, got {self.chunk_steps}")

    @property
    def uses_rgb(self) -> bool:
        return self.variant in ("rgbd", "rgb")

    @property
    def uses_depth(self) -> bool:
        return self.variant in ("rgbd", "depth")

    @property
    def map_size(self) -> int:
        """Side of the RGB / depth feature maps (7 at 224 px)."""
        return self.image_size // BACKBONE_STRIDE

    @property
    def head_dim(self) -> int:
        """Values of the head's last layer: the outputs of every chunk step (24 x K)."""
        return self.target_dim * self.chunk_steps

    @property
    def feature_dim(self) -> int:
        """Per-frame feature size fed to the LSTM: fused maps + proprio (1024)."""
        return 2 * self.hidden

    def to_json(self) -> dict[str, Any]:
        obj = dataclasses.asdict(self)
        obj["depth_channels"] = list(self.depth_channels)
        return obj

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> ModelConfig:
        retired_on = sorted(k for k, off in RETIRED.items() if k in obj and obj[k] != off)
        if retired_on:
            raise CheckpointError(f"model config uses {retired_on}, removed after tag experiments-2026-12-23 "
                                  "(that tag's code still runs it)")
        args = {k: v for k, v in obj.items() if k not in RETIRED}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(args) - known)
        if unknown:
            raise CheckpointError(f"model config has unknown keys {unknown}; known: {sorted(known)}")
        args["backbone"] = BackboneConfig(**args.get("backbone", {}))
        if "depth_channels" in args:
            args["depth_channels"] = tuple(args["depth_channels"])
        return cls(**args)


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "small": {"image_size": 96, "hidden": 128, "depth_channels": (8, 8, 16, 16, 32, 32, 64), "depth_stem": "unshuffle",
              "walk_feedback": False},
}


def model_preset(name: str, **overrides: Any) -> ModelConfig:
    """The named preset with ``overrides`` applied (e.g. ``variant="rgb"``)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {sorted(PRESETS)}")
    return ModelConfig(**{"preset": name, **PRESETS[name], **overrides})
