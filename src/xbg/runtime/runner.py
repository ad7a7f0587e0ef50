"""The policy runner: one object shared by closed-loop evaluation and the robot.

It owns the network, the normaliser and a per-frame feature cache. Each new 30 Hz camera
frame is preprocessed exactly as in training and encoded once (``XBGNet.encode_frames``:
YOLO + depth CNN + fusion + proprio MLP); every tick the LSTM (``XBGNet.temporal``) runs
over the 16 cached steps 3 frames (0.1 s) apart, newest included. A tick therefore costs one
frame's CNNs plus a 16-step LSTM, and equals a batch forward of the same window.

Warm-up: until 46 frames (16 steps spanning 45 frames) are cached, ``push`` returns None,
which the loop turns into HOLD; it never extrapolates from a short window. A camera gap of
more than ``max_gap_frames`` periods (or a stamp going backwards) empties the cache, as a gap
starts a new segment in the dataset and windows never cross segments.

Schedule: the network predicts the state ``lookahead`` (1 s) after its newest frame, so by
default (``schedule="due"``) each output is held back and sent when its time comes: the
robot is where the operator's robot was at that moment of the demonstration, and its own
state, fed back, looks like training's. The authors' runtime sends each output at once
(``schedule="now"``): the robot then runs up to a second ahead of the person it answers
and its state history is one training never showed (measured in the simulator: the neck
turned towards where the person would be 1 s later, and the view left the recording's
from the first second). With "due", the first command is due ``lookahead`` after warm-up.

A chunk network (``ModelConfig.chunk_steps`` K > 1) predicts the states 0.1 s apart up to
``lookahead``; each is due at its own time, so at every tick K predictions are due, one from
each of the K windows that ended 0.1, 0.2, ... s before it, each at its own horizon. The
runner sends their mean (as ACT's temporal ensembling, with equal weights). A one-output
network has one prediction due.

The window geometry (steps, stride, lookahead, depth clamp) is the checkpoint's own
(``WindowConfig``, recorded at training time); ``RunnerConfig`` holds only what the runtime
chooses (device, precision, layout, schedule).

The fed-back state is ``[8 low-passed currents, 21 measured joints, 3 walking values]``.
The walking values are the goal actually *sent* on the previous tick, after the gate's
clip / dead-band / slew (0 during HOLD): training sees the operator command that was
applied to the robot at that frame, and the gate's output is what was applied here.
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from xbg.dataset.image import depth_unit, resize_crop_depth, resize_crop_rgb
from xbg.dataset.stats import NormStats
from xbg.model.int8 import Ranges, int8_depth_cnn
from xbg.model.precision import native_bf16
from xbg.spec.control import RunnerFrame
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import SCHEDULES, TIMING
from xbg.windows.dataset import WindowConfig

if TYPE_CHECKING:
    from xbg.model.xbg_net import XBGNet


@dataclass(frozen=True, kw_only=True)
class RunnerConfig:
    """What the runtime chooses for a network (the window geometry is the checkpoint's)."""

    max_gap_frames: float = 2.5
    """A camera stamp more than this many periods after the previous one restarts warm-up."""
    bf16: bool = False
    """Keep the convolutional part (YOLO backbone, depth CNN, fusion conv) in bf16 weights and
    activations; the proprio MLP, LSTM and head stay fp32 (AMX CPUs, CUDA). bf16 weights
    rather than autocast: autocast would re-cast the 12.8 M-weight fusion conv every tick."""
    channels_last: bool = True
    """NHWC memory layout for the convolutions (oneDNN's fast path; ~1.3x in fp32 on a Xeon)."""
    device: str = "cpu"
    schedule: str = "due"
    """"due": send each output when its time comes; "now": as soon as it exists (the authors')."""
    depth_int8: Ranges | None = None
    """Run the depth CNN in int8 with these activation ranges (``xbg.model.int8``; CPU, fp32
    otherwise); None: fp32."""

    def __post_init__(self) -> None:
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}")
        if self.depth_int8 is not None and (self.bf16 or self.device != "cpu"):
            raise ValueError(f"the int8 depth CNN runs in fp32 on the CPU only, not with bf16={self.bf16} on {self.device!r}")


def compute_path(config: RunnerConfig) -> str:
    """What the runner computes with, for the session's log: precision, layout, threads, CPU;
    a warning where the policy's bf16 is emulated (the policy file decides the precision, so
    it is kept: a robot runs what was evaluated)."""
    precision = "bf16 convolutions" if config.bf16 else "fp32"
    if config.depth_int8 is not None:
        precision += " with an int8 depth CNN"
    layout = "channels-last" if config.channels_last else "NCHW"
    line = f"{precision}, {layout}, {torch.get_num_threads()} torch thread(s) on {config.device}"
    if config.device == "cpu":
        line += f" ({torch.backends.cpu.get_cpu_capability()})"
        if config.bf16 and not native_bf16():
            line += "; WARNING: this CPU has neither AVX512-BF16 nor AMX, bf16 is emulated and slower than fp32"
    return line


@dataclass(frozen=True, kw_only=True)
class PreparedFrame:
    """A frame at model size. ``rgb`` (1, 3, S, S) f32 [0, 1], ``depth`` (1, 1, S, S) f32 [0, 1],
    ``state`` (1, 32) z-scored; ``rgb_u8`` (S, S, 3) and ``depth_mm`` (S, S) are the crops
    (the dataset's stored form, for recording)."""

    time_s: float
    rgb: torch.Tensor
    depth: torch.Tensor
    state: torch.Tensor
    rgb_u8: np.ndarray
    depth_mm: np.ndarray


class PolicyRunner:
    """Streams frames through a cached-feature XBGNet; see the module docstring."""

    name = "network"

    def __init__(
        self, model: XBGNet, stats: NormStats, spec: RobotSpec, *, window: WindowConfig | None = None,
        config: RunnerConfig | None = None,
    ) -> None:
        self.config = config or RunnerConfig()
        self.window = window or WindowConfig()
        self.spec = spec
        mc = model.config
        if mc.state_dim != spec.state_dim or mc.target_dim != spec.target_dim:
            raise CheckpointError(
                f"model maps {mc.state_dim} -> {mc.target_dim} features, robot {spec.name!r} needs "
                f"{spec.state_dim} -> {spec.target_dim}"
            )
        stats.check_names(spec.state_names, source="checkpoint stats")
        self.model = _prepare_model(model, self.config)
        self._image_dtype = torch.bfloat16 if self.config.bf16 else torch.float32
        self._layout = torch.channels_last if self.config.channels_last else torch.contiguous_format
        self.image_size = mc.image_size
        self.stats = stats
        tgt = stats.target_slice(spec)
        self._out_mean = stats.mean[tgt].astype(np.float64)
        self._out_std = stats.std[tgt].astype(np.float64)
        self._cache: deque[torch.Tensor] = deque(maxlen=self.frames_needed)
        self._last_time_s: float | None = None
        self._last_output: np.ndarray | None = None
        self._last_belief: np.ndarray | None = None
        # (newest frame's stamp, (K, Y) outputs) of the windows whose predictions are not all
        # past yet.
        self._history: deque[tuple[float, np.ndarray]] = deque()
        # Chunk step k is meant for its window's newest frame + its horizon; half a frame of
        # slack absorbs stamp jitter ("now": -inf, every step of the newest window is due).
        w = self.window
        horizon_frames = w.stride * (w.lookahead_steps - np.arange(mc.chunk_steps - 1, -1, -1))
        early_s = np.inf if self.config.schedule == "now" else 0.0
        self._send_after_s = (horizon_frames - 0.5) / TIMING.camera_hz - early_s
        self._due: np.ndarray | None = None

    @property
    def frames_needed(self) -> int:
        """Cached frames a full window spans (46 by default)."""
        return self.window.stride * (self.window.steps - 1) + 1

    @classmethod
    def from_checkpoint(
        cls, path: Path, *, spec: RobotSpec | None = None, config: RunnerConfig | None = None
    ) -> PolicyRunner:
        """Load a manifest-verified checkpoint (pickles and corrupted files are refused), with
        the window geometry it was trained on; ``config`` is the runtime's choice."""
        from xbg.model.checkpoint import load_checkpoint
        from xbg.spec.robot import robot_spec

        cfg = config or RunnerConfig()
        ckpt = load_checkpoint(Path(path), expected_spec=spec, device=cfg.device)
        window = ckpt.info.get("window")  # absent only in checkpoints saved without a window: the default
        return cls(ckpt.model, ckpt.stats, spec or robot_spec(ckpt.info["robot"]),
                   window=None if window is None else WindowConfig(**window), config=cfg)

    # -- per tick ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every cached frame: the next ``frames_needed`` pushes are warm-up."""
        self._cache.clear()
        self._last_time_s = None
        self._last_output = None
        self._last_belief = None
        self._history.clear()
        self._due = None

    @property
    def cached_frames(self) -> int:
        return len(self._cache)

    def preprocess(self, frame: RunnerFrame) -> PreparedFrame:
        """Training preprocessing: resize shorter side + centre crop, depth 4 m clamp, z-score."""
        s = self.image_size
        rgb_u8 = resize_crop_rgb(np.asarray(frame.rgb), s)
        depth_mm = resize_crop_depth(np.asarray(frame.depth_mm), s)
        state = np.concatenate([
            np.asarray(frame.motor_current, np.float64).reshape(-1),
            np.asarray(frame.joint_pos_rad, np.float64).reshape(-1),
            np.asarray(frame.walk_goal, np.float64).reshape(-1),
        ])
        if state.shape != (self.spec.state_dim,):
            raise ValueError(f"state has {state.shape[0]} features, expected {self.spec.state_dim}")
        dev = self.config.device
        rgb = torch.from_numpy(rgb_u8).permute(2, 0, 1)[None].to(dev, torch.float32) / 255.0
        depth = torch.from_numpy(depth_unit(depth_mm, self.window.depth_clamp_mm))[None, None].to(dev)
        rgb = rgb.to(self._image_dtype).contiguous(memory_format=self._layout)
        depth = depth.to(self._image_dtype).contiguous(memory_format=self._layout)
        z = torch.from_numpy(self.stats.state(state))[None].to(dev)
        return PreparedFrame(
            time_s=float(frame.time_s), rgb=rgb, depth=depth, state=z, rgb_u8=rgb_u8, depth_mm=depth_mm
        )

    def is_repeat(self, prepared: PreparedFrame) -> bool:
        """The frame has the previous frame's stamp: ``infer`` will not encode it."""
        return prepared.time_s == self._last_time_s

    @torch.inference_mode()
    def rgb_features(self, prepared: PreparedFrame) -> torch.Tensor:
        """The backbone's maps of the frame, (1, 256, S/32, S/32), for ``infer(rgb_features=)``."""
        return self.model.rgb_features(prepared.rgb)

    @torch.inference_mode()
    def infer(self, prepared: PreparedFrame, *, rgb_features: torch.Tensor | None = None) -> np.ndarray | None:
        """Cache this frame's features; the (24,) de-normalised output due now (see the
        module docstring's schedule), or None during warm-up and before the first is due.
        ``rgb_features``: this frame's backbone maps if already computed (``rgb_features``,
        possibly by another runner whose backbone is the same).

        A frame with the same stamp as the previous one (a repeated camera frame) is not
        cached again: the previous output is returned, so the window keeps its 0.1 s steps.
        """
        t = prepared.time_s
        last = self._last_time_s
        if self.is_repeat(prepared):
            return None if self._due is None else self._due.copy()
        if last is not None and (t < last or t - last > self.config.max_gap_frames / TIMING.camera_hz):
            self.reset()
        try:
            feature = self.model.encode_frames(prepared.rgb, prepared.depth, prepared.state,
                                               rgb_features=rgb_features)[0].float()  # fmt: skip
            self._cache.append(feature)
            self._last_time_s = t
            self._last_belief = self._belief(feature)
            if len(self._cache) < self.frames_needed:
                return None
            window = torch.stack(list(self._cache)[:: self.window.stride])[None]
            z = self.model.temporal(window)[0]  # (K, Y): every chunk step, horizons ascending
        except Exception:
            self.reset()  # a half-updated cache would misalign every later window
            raise
        out = z.float().cpu().numpy().astype(np.float64) * self._out_std + self._out_mean  # (K, Y)
        self._last_output = out[-1]
        return self._scheduled(t, out)

    def _scheduled(self, now_s: float, out: np.ndarray) -> np.ndarray | None:
        """Append ``out`` (K, Y); the mean of the chunk steps due at ``now_s`` (None: none yet)."""
        self._history.append((now_s, out))
        stamps = np.array([s for s, _ in self._history])
        # Per chunk step k, the newest window whose step k is due (-1: none yet).
        newest = [int(np.searchsorted(stamps + after_s, now_s, side="right")) - 1 for after_s in self._send_after_s]
        due_rows = [self._history[i][1][k] for k, i in enumerate(newest) if i >= 0]
        for _ in range(max(newest[-1], 0)):  # older than the longest step's window: every step past
            self._history.popleft()
        if due_rows:
            self._due = np.mean(due_rows, axis=0)
        return None if self._due is None else self._due.copy()

    def _belief(self, feature: torch.Tensor) -> np.ndarray | None:
        head = self.model.behaviour_head
        if head is None:
            return None
        # The head reads one frame's fused image features (the first ``hidden`` values), as in
        # training; it stays fp32 under ``bf16`` like the rest after the convolutions.
        logits = head(feature[: self.model.config.hidden])
        return torch.softmax(logits, dim=-1).cpu().numpy().astype(np.float64)

    @property
    def latest_output(self) -> np.ndarray | None:
        """The newest network output (24,), whether or not it is due yet."""
        return None if self._last_output is None else self._last_output.copy()

    @property
    def latest_belief(self) -> np.ndarray | None:
        """(C,) probabilities over ``BEHAVIOURS`` that the newest frame shows each behaviour:
        the training-time behaviour head on that frame alone (no LSTM, no history). None
        before the first frame and for a network trained without the head."""
        return None if self._last_belief is None else self._last_belief.copy()

    def push(self, frame: RunnerFrame) -> np.ndarray | None:
        """``infer(preprocess(frame))``: (24,) ``[joint_pos_rad 21, walk 3]`` or None (warm-up)."""
        return self.infer(self.preprocess(frame))


def same_backbone(a: PolicyRunner, b: PolicyRunner) -> bool:
    """Both networks have an RGB backbone computing the same function: equal settings (where
    its weights were read from aside) and equal weights and statistics, bit for bit."""
    x, y = a.model.backbone, b.model.backbone
    if x is None or y is None or replace(x.config, weights=None) != replace(y.config, weights=None):
        return False
    sx, sy = x.state_dict(), y.state_dict()
    return sx.keys() == sy.keys() and all(sx[k].dtype == sy[k].dtype and torch.equal(sx[k], sy[k]) for k in sx)


def stream_key(runner: PolicyRunner) -> tuple[object, ...]:
    """What two runners must share to emit on the same ticks from the same frames: robot, image
    size, window, runtime settings and chunk (the int8 depth CNNs' ranges are each network's)."""
    return (runner.spec.name, runner.image_size, runner.window, replace(runner.config, depth_int8=None),
            runner.model.config.chunk_steps)  # fmt: skip


def _prepare_model(model: XBGNet, config: RunnerConfig) -> XBGNet:
    """The model on ``config.device`` in eval mode, with the requested layout and precision.

    A copy is made when the layout or precision changes, so the caller's model is untouched.
    """
    if config.bf16 or config.channels_last or config.depth_int8 is not None:
        model = copy.deepcopy(model)
    model = model.to(config.device).eval()
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    if config.depth_int8 is not None:
        if model.depth_cnn is None:
            raise CheckpointError("an int8 depth CNN was asked of a network without a depth branch")
        model.depth_cnn = int8_depth_cnn(model.depth_cnn, config.depth_int8, image_size=model.config.image_size)
    if config.bf16:
        for name in ("backbone", "depth_cnn", "fusion"):
            part = getattr(model, name, None)
            if part is not None:
                part.to(torch.bfloat16)
    return model
