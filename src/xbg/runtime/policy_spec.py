"""A policy is a file: which networks, how the runner sends their outputs, and the gate's settings.

``xbg train`` and ``xbg demo`` write one (``policy.json``); ``xbg eval --policy FILE`` evaluates
it and ``xbg run --policy FILE`` deploys it, so the robot runs exactly what was measured. The
file pins each checkpoint by the sha256 of its ``manifest.json`` (which lists the sha256 of
every file of the checkpoint, verified on every load), so a checkpoint retrained or edited
in place is refused. Paths are stored relative to the file's directory, so a directory
holding a policy and its checkpoints can be moved or copied as a whole.

The file's own sha256 (``policy_sha256``) names the policy in evaluation reports and in
``xbg run``'s log.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from xbg.dataset.atomic import sha256_file, write_bytes_atomic
from xbg.model.checkpoint import INFO_FILE
from xbg.model.manifest import MANIFEST
from xbg.runtime.gate_config import GateConfig
from xbg.spec.errors import CheckpointError
from xbg.spec.timing import SCHEDULES

if TYPE_CHECKING:
    from xbg.model.int8 import Ranges

POLICY_FORMAT = "xbg-policy-1"
POLICY_FILE = "policy.json"


def trained_depth_model(checkpoint: Path) -> str | None:
    """The simulator's depth model (``xbg.sim.depth_model``) of the episodes a checkpoint was
    trained on, as training recorded it (``summary["depth_models"]``); None where it records
    not exactly one: real-robot logs only, a mix, or a checkpoint from before the record."""
    info = json.loads((Path(checkpoint) / INFO_FILE).read_text())
    models = info.get("summary", {}).get("depth_models")
    return models[0] if isinstance(models, list) and len(models) == 1 else None


def checkpoint_sha256(checkpoint: Path) -> str:
    """The sha256 of ``checkpoint/manifest.json``: it lists every file's sha256, so it pins them all."""
    manifest = Path(checkpoint) / MANIFEST
    if not Path(checkpoint).exists():
        raise CheckpointError(f"{checkpoint}: no such checkpoint directory")
    if not manifest.is_file():
        raise CheckpointError(f"{checkpoint}: not a checkpoint directory (no {MANIFEST})")
    return sha256_file(manifest)


@dataclass(frozen=True, kw_only=True)
class PolicySpec:
    """Everything that decides what the robot is sent, given its observations.

    Attributes:
        checkpoint: the network's checkpoint directory (its joints; its walking values too
            unless ``walking_checkpoint``).
        ensemble_checkpoints: more networks whose outputs are averaged with ``checkpoint``'s
            (``EnsembleRunner``), in that place: joints and walking values, under the walking
            split and its agreement too. Empty: the one network.
        walking_checkpoint: a network whose walking values are sent instead (``SplitRunner``).
        walk_start_agree: with a walking checkpoint, a standing robot starts a walk only when
            the checkpoint's own walking values ask for one too, some value at least this far
            from zero (full-scale fraction); None: whenever the walking network asks.
        schedule: "due" (each output sent when the time it predicts comes) or "now".
        bf16: the convolutions in bf16 (``RunnerConfig.bf16``): changes the outputs slightly.
        depth_int8: the depth CNNs in int8 on the CPU (``xbg.model.int8``): the activation
            ranges of the checkpoint's and of the walking checkpoint's (None without one),
            calibrated on recorded frames (``xbg policy --depth-int8``); None: fp32. Changes
            the outputs by the error ``xbg policy`` prints.
        gate: the safety gate's settings.
    """

    checkpoint: Path
    ensemble_checkpoints: tuple[Path, ...] = ()
    walking_checkpoint: Path | None = None
    walk_start_agree: float | None = None
    schedule: str = "due"
    bf16: bool = False
    depth_int8: tuple[Ranges, Ranges | None] | None = None
    gate: GateConfig = field(default_factory=GateConfig)

    def __post_init__(self) -> None:
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}")
        if self.depth_int8 is not None:
            if self.ensemble_checkpoints:
                raise ValueError("depth_int8 holds one network's ranges: not with ensemble_checkpoints")
            if self.bf16:
                raise ValueError("depth_int8 and bf16 exclude each other: the int8 depth CNN runs beside fp32 parts")
            if (self.depth_int8[1] is None) != (self.walking_checkpoint is None):
                raise ValueError("depth_int8 needs the walking checkpoint's ranges exactly when there is a walking checkpoint")
        if self.walk_start_agree is not None:
            if self.walking_checkpoint is None:
                raise ValueError("walk_start_agree needs a walking checkpoint")
            if not 0.0 < self.walk_start_agree <= 1.0:
                raise ValueError(f"walk_start_agree must be in (0, 1], got {self.walk_start_agree}")

    @property
    def label(self) -> str:
        """A short human name: ``run/epoch_4``, ``mean of run/epoch_4 + run_1/epoch_4`` (an
        ensemble) or ``run/epoch_4 + walking run_walking/epoch_4 (agree 0.2)``."""
        def short(p: Path) -> str:
            return f"{p.parent.name}/{p.name}"

        text = " + ".join(short(p) for p in (self.checkpoint, *self.ensemble_checkpoints))
        if self.ensemble_checkpoints:
            text = f"mean of {text}"
        if self.walking_checkpoint is not None:
            text += f" + walking {short(self.walking_checkpoint)}"
            if self.walk_start_agree is not None:
                text += f" (agree {self.walk_start_agree:g})"
        return text

    def to_json(self, *, relative_to: Path | None = None) -> dict[str, Any]:
        """The file's content: paths relative to ``relative_to`` (the file's directory), each
        checkpoint with its manifest's sha256."""
        def where(p: Path) -> str:
            return str(p) if relative_to is None else os.path.relpath(Path(p).absolute(), Path(relative_to).absolute())

        walking = self.walking_checkpoint
        obj = {
            "format": POLICY_FORMAT,
            "checkpoint": {"path": where(self.checkpoint), "sha256": checkpoint_sha256(self.checkpoint)},
            "walking_checkpoint": None if walking is None else {"path": where(walking),
                                                                "sha256": checkpoint_sha256(walking)},
            "walk_start_agree": self.walk_start_agree,
            "schedule": self.schedule,
            "bf16": self.bf16,
            "gate": self.gate.to_json(),
        }  # fmt: skip
        if self.ensemble_checkpoints:  # written only when set, as depth_int8: other files keep their bytes
            obj["ensemble_checkpoints"] = [{"path": where(p), "sha256": checkpoint_sha256(p)}
                                           for p in self.ensemble_checkpoints]  # fmt: skip
        if self.depth_int8 is not None:  # written only when set: fp32 policy files keep their bytes
            joints, walking_ranges = self.depth_int8
            obj["depth_int8"] = {"checkpoint": [list(r) for r in joints],
                                 "walking_checkpoint": None if walking_ranges is None else [list(r) for r in walking_ranges]}
        return obj

    @classmethod
    def from_json(cls, obj: dict[str, Any], *, base: Path, source: str) -> PolicySpec:
        """Parse and check a policy file's content; each checkpoint's manifest must still have
        the sha256 recorded. ``base``: the directory relative paths start from."""
        def fail(message: str) -> CheckpointError:
            return CheckpointError(f"{source}: {message}")

        if not isinstance(obj, dict) or obj.get("format") != POLICY_FORMAT:
            got = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
            raise fail(f"format {got!r}, expected {POLICY_FORMAT!r} (written by xbg train or xbg demo)")
        expected = {"format", "checkpoint", "walking_checkpoint", "walk_start_agree", "schedule", "bf16", "gate"}
        optional = {"depth_int8", "ensemble_checkpoints"}
        if not expected <= set(obj) <= expected | optional:
            raise fail(f"fields {sorted(set(obj))}, expected {sorted(expected)} and optionally {sorted(optional)}")

        def ranges(entry: Any, name: str) -> Ranges:
            if (not isinstance(entry, list) or not entry
                    or not all(isinstance(r, list) and len(r) == 2 and all(isinstance(v, (int, float)) for v in r) for r in entry)):
                raise fail(f"depth_int8.{name} must be a list of [min, max] pairs, got {entry!r}")
            return tuple((float(lo), float(hi)) for lo, hi in entry)

        int8 = obj.get("depth_int8")
        if int8 is not None:
            if not isinstance(int8, dict) or set(int8) != {"checkpoint", "walking_checkpoint"}:
                raise fail(f"depth_int8 must be {{\"checkpoint\": ..., \"walking_checkpoint\": ...}}, got {int8!r}")
            int8 = (ranges(int8["checkpoint"], "checkpoint"),
                    None if int8["walking_checkpoint"] is None else ranges(int8["walking_checkpoint"], "walking_checkpoint"))

        def checkpoint(entry: Any, name: str) -> Path:
            if not isinstance(entry, dict) or set(entry) != {"path", "sha256"}:
                raise fail(f"{name} must be {{\"path\": ..., \"sha256\": ...}}, got {entry!r}")
            path = (base / entry["path"]).resolve()
            try:
                actual = checkpoint_sha256(path)
            except CheckpointError as exc:
                raise fail(f"{name}: {exc}") from None
            if actual != entry["sha256"]:
                raise fail(f"{name} {path}: its manifest's sha256 is {actual}, the policy was made with "
                           f"{entry['sha256']} (the checkpoint changed since)")
            return path

        members = obj.get("ensemble_checkpoints", [])
        if not isinstance(members, list) or (not members and "ensemble_checkpoints" in obj):
            raise fail(f"ensemble_checkpoints must be a non-empty list of checkpoints, got {members!r}")
        ensemble = tuple(checkpoint(entry, f"ensemble_checkpoints[{i}]") for i, entry in enumerate(members))
        gate = obj["gate"]
        if not isinstance(gate, dict):
            raise fail(f"gate must be an object, got {gate!r}")
        try:
            gate_config = GateConfig.from_json(gate)
        except (TypeError, ValueError) as exc:
            raise fail(str(exc)) from None
        try:
            return cls(
                checkpoint=checkpoint(obj["checkpoint"], "checkpoint"), ensemble_checkpoints=ensemble,
                walking_checkpoint=None if obj["walking_checkpoint"] is None
                else checkpoint(obj["walking_checkpoint"], "walking_checkpoint"),
                walk_start_agree=obj["walk_start_agree"], schedule=obj["schedule"], bf16=bool(obj["bf16"]),
                depth_int8=int8, gate=gate_config,
            )  # fmt: skip
        except (TypeError, ValueError) as exc:
            raise fail(str(exc)) from None

    def write(self, path: Path) -> str:
        """Write the policy file atomically; returns its sha256."""
        data = (json.dumps(self.to_json(relative_to=Path(path).parent), indent=2) + "\n").encode()
        write_bytes_atomic(Path(path), data)
        return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True, kw_only=True)
class LoadedPolicy:
    """A policy file read and verified: its spec, where it was read from, its sha256."""

    spec: PolicySpec
    path: Path
    sha256: str

    @property
    def label(self) -> str:
        return f"{self.path} ({self.sha256[:12]})"


def load_policy(path: Path) -> LoadedPolicy:
    """Read ``path`` (a policy file, or a directory holding ``policy.json``) and verify it."""
    path = Path(path)
    if path.is_dir():
        path = path / POLICY_FILE
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"{path}: cannot read the policy file ({exc.strerror})") from None
    try:
        obj = json.loads(data)
    except ValueError as exc:
        raise CheckpointError(f"{path}: not JSON ({exc})") from None
    spec = PolicySpec.from_json(obj, base=path.parent, source=str(path))
    return LoadedPolicy(spec=spec, path=path, sha256=hashlib.sha256(data).hexdigest())


def build_runner(spec: PolicySpec, *, device: str = "cpu", robot: Any = None) -> Any:
    """The runner of ``spec``: a ``PolicyRunner``, an ``EnsembleRunner`` of several, either
    under a ``SplitRunner`` with a walking network. ``robot``: the ``RobotSpec`` driven
    (default: the checkpoint's)."""
    from xbg.runtime.ensemble import EnsembleRunner
    from xbg.runtime.runner import PolicyRunner, RunnerConfig
    from xbg.runtime.walking_split import SplitRunner

    int8 = spec.depth_int8 or (None, None)
    config = RunnerConfig(device=device, bf16=spec.bf16, schedule=spec.schedule, depth_int8=int8[0])
    joints: PolicyRunner | EnsembleRunner = PolicyRunner.from_checkpoint(spec.checkpoint, spec=robot, config=config)
    if spec.ensemble_checkpoints:
        joints = EnsembleRunner([joints] + [PolicyRunner.from_checkpoint(p, spec=robot, config=config)
                                            for p in spec.ensemble_checkpoints])  # fmt: skip
    if spec.walking_checkpoint is None:
        return joints
    walking = PolicyRunner.from_checkpoint(spec.walking_checkpoint, spec=robot,
                                           config=dataclasses.replace(config, depth_int8=int8[1]))
    return SplitRunner(joints, walking, walk_start_agree=spec.walk_start_agree)
