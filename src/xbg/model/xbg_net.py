"""The XBG network (the authors' ``XBGdv2_2`` and its two ablations).

Per frame: YOLOv8n backbone (RGB) and depth CNN give two (256, 7, 7) maps; they are stacked
to (512, 7, 7) and a 7x7 conv (no padding) + ReLU fuses them to ``hidden`` (512) values; the
32-dim state passes an MLP 32 -> 512 -> 512 (ReLU); the two are concatenated to 1024.
Over the window: Dropout(0.15) -> LSTM(1024 -> 512) -> last step -> Dropout -> 512 -> 512
(ReLU) -> 24 per chunk step. Trainable parameters: rgbd 17,131,512; rgb 10,127,384; depth 10,708,984.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from xbg.model.backbone import BACKBONE_CHANNELS, YoloBackbone
from xbg.model.config import WALK_INPUTS, ModelConfig
from xbg.model.depth_cnn import DepthCNN


@dataclass(frozen=True)
class NetOutputs:
    """What ``XBGNet.forward`` returns.

    Attributes:
        chunk: (B, K, Y) z-scored predictions, horizons ascending: step k is the state
            ``lookahead - K + 1 + k`` window steps after the newest frame (K = ``chunk_steps``;
            K = 1 is the paper's one output).
        behaviour: (N, C) behaviour logits of every encoded frame (N distinct frames with
            ``frame_index``, else B * T), or None for a network without a behaviour head.
    """

    chunk: torch.Tensor
    behaviour: torch.Tensor | None = None

    @property
    def last(self) -> torch.Tensor:
        """(B, Y): the prediction ``lookahead`` after the newest frame (the chunk's last step)."""
        return self.chunk[:, -1]


class MapFusion(nn.Conv2d):
    """(N, C, m, m) -> (N, out): a convolution whose m x m kernel spans its whole input map.

    Such a convolution is one matrix product over the flattened map. Computed as that, with
    the convolution's own parameters (checkpoints load unchanged), it is the same function up
    to float rounding and far faster on a CPU, where oneDNN runs a 7x7 kernel on a 7x7 map as a
    general convolution: 60 ms against 3 ms per frame at the paper's 512 -> 512 on one core,
    half the paper network's fp32 tick (``benchmarks/tick_latency.py`` times both). At the
    small preset's 3x3 it makes no difference.
    """

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        if tuple(maps.shape[-2:]) != self.kernel_size:
            raise ValueError(f"image maps of {tuple(maps.shape[-2:])} where the fusion kernel is {self.kernel_size}: "
                             "frames of another size than the network's")  # fmt: skip
        weight = self.weight
        if not weight.is_contiguous() and weight.is_contiguous(memory_format=torch.channels_last):
            # NHWC weights (``set_channels_last``): flatten both in (h, w, c) order, a free view
            # of the weight; flattening them in (c, h, w) order copied all 12.8 M every frame.
            return F.linear(maps.permute(0, 2, 3, 1).flatten(1), weight.permute(0, 2, 3, 1).flatten(1), self.bias)
        return F.linear(maps.flatten(1), weight.flatten(1), self.bias)


class XBGNet(nn.Module):
    """RGB-D + proprioception -> LSTM -> z-scored joint positions and walking values."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        h = config.hidden
        fused_in = 0
        self.backbone: YoloBackbone | None = None
        self.depth_cnn: DepthCNN | None = None
        if config.uses_rgb:
            self.backbone = YoloBackbone(config.backbone)
            fused_in += BACKBONE_CHANNELS
        if config.uses_depth:
            self.depth_cnn = DepthCNN(config.depth_channels, stem=config.depth_stem)
            fused_in += self.depth_cnn.out_channels
        # Kernel = map size: collapses the map to 1x1, as the paper's 7x7 kernel at 224 px.
        self.fusion = MapFusion(fused_in, h, kernel_size=config.map_size)
        self.proprio = nn.Sequential(
            nn.Linear(config.state_dim, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU()
        )
        keep = torch.ones(config.state_dim)
        if not config.walk_feedback:
            keep[-WALK_INPUTS:] = 0.0
        self.register_buffer("state_keep", keep, persistent=False)
        self.drop_in = nn.Dropout(config.drop_rate)
        self.lstm = nn.LSTM(config.feature_dim, h, num_layers=1, batch_first=True)
        self.head = nn.Sequential(nn.Dropout(config.drop_rate), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, config.head_dim))
        self.behaviour_head = nn.Linear(h, config.behaviour_classes) if config.behaviour_classes else None
        self.memory_format = torch.contiguous_format

    def set_channels_last(self, enabled: bool = True) -> XBGNet:
        """Store conv weights and feed image frames as NHWC (faster convolutions on CPU and GPU).

        A speed setting only: outputs are the same up to float rounding.
        """
        self.memory_format = torch.channels_last if enabled else torch.contiguous_format
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                module.to(memory_format=self.memory_format)
        return self

    def rgb_features(self, rgb: torch.Tensor) -> torch.Tensor:
        """Backbone maps: (N, 3, H, W) in [0, 1] -> (N, 256, H/32, W/32)."""
        if self.backbone is None:
            raise ValueError(f"variant {self.config.variant!r} has no RGB backbone")
        return self.backbone(rgb)

    def encode_frames(
        self,
        rgb: torch.Tensor | None,
        depth: torch.Tensor | None,
        state: torch.Tensor,
        *,
        rgb_features: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Everything before the LSTM, per frame.

        Args:
            rgb: (N, 3, H, W) float in [0, 1]; ignored (may be None) for "depth" or when
                ``rgb_features`` is given.
            depth: (N, 1, H, W) float in [0, 1] (4 m clamp); ignored (may be None) for "rgb".
            state: (N, S) z-scored proprioception.
            rgb_features: optional precomputed backbone maps (N, 256, H/32, W/32), e.g. from
                the training feature cache of a frozen backbone.

        Returns:
            (N, 2 * hidden) features (1024 for the paper's network).
        """
        maps = []
        if self.config.uses_rgb:
            if rgb_features is None:
                if rgb is None:
                    raise ValueError("rgb is required for variants with an RGB branch")
                rgb_features = self.rgb_features(rgb)
            maps.append(rgb_features)
        if self.depth_cnn is not None:
            if depth is None:
                raise ValueError("depth is required for variants with a depth branch")
            maps.append(self.depth_cnn(depth))
        stacked = maps[0] if len(maps) == 1 else torch.cat(maps, dim=1)
        fused = torch.relu(self.fusion(stacked))
        return torch.cat([fused, self.proprio(state * self.state_keep)], dim=1)

    def temporal(self, features: torch.Tensor) -> torch.Tensor:
        """(B, T, 2 * hidden) per-frame features -> (B, K, Y) z-scored predictions from the
        LSTM's last step, horizons ascending (``NetOutputs.chunk``)."""
        out, _ = self.lstm(self.drop_in(features))
        return self.head(out[:, -1]).unflatten(1, (self.config.chunk_steps, self.config.target_dim))

    def forward(
        self,
        rgb: torch.Tensor | None,
        depth: torch.Tensor | None,
        state: torch.Tensor,
        *,
        rgb_features: torch.Tensor | None = None,
        frame_index: torch.Tensor | None = None,
    ) -> NetOutputs:
        """(B, T, 3, H, W) rgb in [0, 1], (B, T, 1, H, W) depth in [0, 1], (B, T, S) z-scored
        state -> ``NetOutputs`` (chunk (B, K, Y), behaviour logits (B * T, C) if a head).

        ``rgb_features`` (B, T, 256, h, w) replaces ``rgb`` when given. With ``frame_index``
        (B, T) int64 the inputs are instead N distinct frames, (N, 3, H, W) / (N, 1, H, W) /
        (N, S) / (N, 256, h, w), each encoded once, and window step (b, t) reads frame
        ``frame_index[b, t]``: the same function and gradients as passing the frames
        repeated, at the cost of N frame encodings instead of B * T (behaviour logits (N, C)).
        """
        if frame_index is not None:
            feats = self.encode_frames(
                self._frames(rgb) if rgb_features is None and self.config.uses_rgb else None,
                self._frames(depth) if self.config.uses_depth else None,
                state,
                rgb_features=self._frames(rgb_features),
            )
            # index_select, not feats[frame_index]: the latter's backward is a parallel
            # scatter-add on CPU whose sums change with thread timing (two trainings of the
            # same data and seed drifted apart); index_select's accumulates in index order.
            windows = feats.index_select(0, frame_index.reshape(-1)).reshape(*frame_index.shape, -1)
        else:
            b, t = state.shape[:2]

            def flat(x: torch.Tensor | None) -> torch.Tensor | None:
                return None if x is None else self._frames(x.reshape(b * t, *x.shape[2:]))

            feats = self.encode_frames(
                None if rgb_features is not None or not self.config.uses_rgb else flat(rgb),
                flat(depth) if self.config.uses_depth else None,
                state.reshape(b * t, -1),
                rgb_features=flat(rgb_features),
            )
            windows = feats.reshape(b, t, -1)
        chunk = self.temporal(windows)
        # The behaviour head reads each frame's fused image features (the first ``hidden``).
        behaviour = None if self.behaviour_head is None else self.behaviour_head(feats[:, : self.config.hidden])
        return NetOutputs(chunk=chunk, behaviour=behaviour)

    def _frames(self, x: torch.Tensor | None) -> torch.Tensor | None:
        """Image frames (N, C, H, W) in the model's memory format."""
        return None if x is None else x.contiguous(memory_format=self.memory_format)


def count_parameters(model: nn.Module) -> tuple[int, int]:
    """(trainable, frozen) parameter counts."""
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    frozen = sum(p.numel() for p in model.parameters() if not p.requires_grad)
    return trainable, frozen
