"""The XBG network (the authors' ``XBGdv2_2`` and its two ablations), xbg-reference.md §4.3.

Per frame: YOLOv8n backbone (RGB) and depth CNN give two (256, 7, 7) maps; they are stacked
to (512, 7, 7) and a 7x7 conv (no padding) + ReLU fuses them to ``hidden`` (512) values; the
32-dim state passes an MLP 32 -> 512 -> 512 (ReLU); the two are concatenated to 1024.
Over the window: Dropout(0.15) -> LSTM(1024 -> 512) -> last step -> Dropout -> 512 -> 512
(ReLU) -> 24. Trainable parameters: rgbd 17,131,512; rgb 10,127,384; depth 10,708,984.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from xbg.model.backbone import BACKBONE_CHANNELS, YoloBackbone
from xbg.model.config import WALK_INPUTS, WALK_OUTPUTS, ModelConfig
from xbg.model.depth_cnn import DepthCNN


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
        self.fusion = nn.Conv2d(fused_in, h, kernel_size=config.map_size)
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
        if config.walk_decision:  # z-scores of standing still; training sets them from its statistics
            self.register_buffer("walk_rest_z", torch.zeros(WALK_OUTPUTS))
        self.behaviour_head = nn.Linear(h, config.behaviour_classes) if config.behaviour_classes else None
        # The branch starts as a copy of the first head and its dropout has its own generator:
        # it draws nothing from the global RNG, so the rest of the network initialises and
        # trains bit for bit as without it.
        self.walk_lstm: nn.LSTM | None = None
        self.walk_head: nn.Sequential | None = None
        if config.walk_branch:
            self.walk_lstm = copy.deepcopy(self.lstm)
            self.walk_head = nn.Sequential(OwnDropout(config.drop_rate), *copy.deepcopy(self.head[1:]))
        self.memory_format = torch.contiguous_format

    @property
    def branch_generator(self) -> torch.Generator | None:
        """The generator of the walking branch's dropout (training seeds it; a resume restores
        its state); None without ``walk_branch``."""
        return self.walk_head[0].generator if self.walk_head is not None else None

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
        fused = torch.relu(self.fusion(stacked)).flatten(1)
        return torch.cat([fused, self.proprio(state * self.state_keep)], dim=1)

    def temporal(self, features: torch.Tensor, *, raw: bool = False, branches: bool = False) -> torch.Tensor:
        """(B, T, 2 * hidden) per-frame features -> (B, Y) from the LSTM's last step: the
        state ``lookahead`` after the newest frame.

        ``raw`` returns all the head says (training, and the runner of a chunk): (B, Y + 1)
        before the walking decision with ``walk_decision``; (B, K, Y), horizons ascending, with
        ``chunk_steps`` K > 1.

        With ``walk_branch`` the walking values are the second head's (``walk_lstm``,
        ``walk_head``, on the features detached); ``branches`` (training) instead returns both
        heads' whole outputs stacked on a new dim 1: (B, 2, Y), or (B, 2, K, Y) raw for a chunk.
        """
        features = self.drop_in(features)
        values = self._branch(self.lstm, self.head, features, raw)
        if self.walk_lstm is None or self.walk_head is None:
            if branches:
                raise ValueError("branches needs a model with walk_branch")
            return values
        walk = self._branch(self.walk_lstm, self.walk_head, features.detach(), raw)
        if branches:
            return torch.stack([values, walk], dim=1)
        y = self.config.target_dim
        return torch.cat([values[..., : y - WALK_OUTPUTS], walk[..., y - WALK_OUTPUTS :]], dim=-1)

    def _branch(self, lstm: nn.LSTM, head: nn.Sequential, features: torch.Tensor, raw: bool) -> torch.Tensor:
        out, _ = lstm(features)
        values = head(out[:, -1])
        if self.config.chunk_steps > 1:
            chunk = values.unflatten(1, (self.config.chunk_steps, self.config.target_dim))
            return chunk if raw else chunk[:, -1]
        return values if raw or not self.config.walk_decision else self.decide(values)

    def decide(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, Y + 1) head values -> (B, Y): where the walking logit (the last value) is not
        positive, the walking values become those of standing still (``walk_rest_z``)."""
        y = self.config.target_dim
        walk = raw[:, y - WALK_OUTPUTS : y]
        moving = raw[:, y:] > 0
        rest = self.walk_rest_z.to(walk.dtype)  # (W,), broadcast over the batch
        return torch.cat([raw[:, : y - WALK_OUTPUTS], torch.where(moving, walk, rest)], dim=1)

    def forward(
        self,
        rgb: torch.Tensor | None,
        depth: torch.Tensor | None,
        state: torch.Tensor,
        *,
        rgb_features: torch.Tensor | None = None,
        frame_index: torch.Tensor | None = None,
        with_behaviour: bool = False,
        raw: bool = False,
        branches: bool = False,
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """(B, T, 3, H, W) rgb, (B, T, 1, H, W) depth, (B, T, S) state -> (B, Y) z-scored.

        ``rgb_features`` (B, T, 256, h, w) replaces ``rgb`` when given. With ``frame_index``
        (B, T) int64 the inputs are instead N distinct frames, (N, 3, H, W) / (N, 1, H, W) /
        (N, S) / (N, 256, h, w), each encoded once, and window step (b, t) reads frame
        ``frame_index[b, t]``: the same function and gradients as passing the frames
        repeated, at the cost of N frame encodings instead of B * T.

        ``with_behaviour`` (training, with a ``behaviour_head``) also returns the behaviour
        logits of every encoded frame: (N, C) with ``frame_index``, else (B * T, C).
        ``raw`` (training) returns all the head's values, ``branches`` both heads' (``temporal``).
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
            return self._outputs(feats, windows, with_behaviour, raw, branches)
        b, t = state.shape[:2]

        def flat(x: torch.Tensor | None) -> torch.Tensor | None:
            return None if x is None else self._frames(x.reshape(b * t, *x.shape[2:]))

        feats = self.encode_frames(
            None if rgb_features is not None or not self.config.uses_rgb else flat(rgb),
            flat(depth) if self.config.uses_depth else None,
            state.reshape(b * t, -1),
            rgb_features=flat(rgb_features),
        )
        return self._outputs(feats, feats.reshape(b, t, -1), with_behaviour, raw, branches)

    def _outputs(self, frames: torch.Tensor, windows: torch.Tensor, with_behaviour: bool,
                 raw: bool, branches: bool) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        pred = self.temporal(windows, raw=raw, branches=branches)
        if not with_behaviour:
            return pred
        if self.behaviour_head is None:
            raise ValueError("with_behaviour needs a model with behaviour_classes > 0")
        return pred, self.behaviour_head(frames[:, : self.config.hidden])

    def _frames(self, x: torch.Tensor | None) -> torch.Tensor | None:
        """Image frames (N, C, H, W) in the model's memory format."""
        return None if x is None else x.contiguous(memory_format=self.memory_format)


class OwnDropout(nn.Module):
    """Dropout with masks from its own CPU generator, so its draws leave the global RNG (and
    every other layer's masks) as they would be without it. The masks are drawn on the CPU and
    moved: meant for small inputs, such as a head's (B, hidden) values."""

    def __init__(self, p: float) -> None:
        super().__init__()
        self.p = p
        self.generator = torch.Generator().manual_seed(0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0:
            return x
        keep = torch.rand(x.shape, generator=self.generator) >= self.p
        return x * keep.to(x.device, x.dtype) / (1.0 - self.p)


def count_parameters(model: nn.Module) -> tuple[int, int]:
    """(trainable, frozen) parameter counts."""
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    frozen = sum(p.numel() for p in model.parameters() if not p.requires_grad)
    return trainable, frozen
