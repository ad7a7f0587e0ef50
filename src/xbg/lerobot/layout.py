"""LeRobotDataset v3.0 as xbg writes and reads it: paths, feature keys, value names, slices.

A v3.0 directory (LeRobot's ``CODEBASE_VERSION = "v3.0"``)::

    meta/info.json                                   features, fps, totals, path templates
    meta/stats.json                                  {feature: {min, max, mean, std, count, q01 ... q99}}
    meta/tasks.parquet                               task_index, indexed by the task string (pandas)
    meta/episodes/chunk-000/file-000.parquet         one row per episode: lengths, file indices, offsets
    meta/modality.json                               named slices of state and action (GR00T)
    data/chunk-CCC/file-FFF.parquet                  one row per frame, one row group per episode
    videos/observation.images.head_rgb/chunk-CCC/file-FFF.mp4   episodes end to end

xbg's frames map onto it as follows (``frame_features``):

- ``observation.state`` (32,) float32: xbg's state, ``[currents, joint positions, walking
  goal]`` in ``RobotSpec.state_names`` order;
- ``action`` (24,) float32: ``[joint positions, walking goal]`` of the *next* frame (the last
  frame repeats its own), the one-frame-ahead form of the targets xbg trains on;
- ``observation.images.head_rgb``: H.264 video, yuv420p; ``observation.images.head_depth``:
  16-bit greyscale PNG per frame in millimetres (an ``image`` feature: exact);
- ``xbg.timestamp_s`` (float64, the recording clock) and ``xbg.segment`` (int64): the two
  per-frame fields LeRobot has no place for, so a re-import is exact;
- tasks are behaviour names (``xbg.spec.behaviours``), ``unknown`` for unlabelled frames.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from xbg.spec.errors import DataError, XbgError
from xbg.spec.robot import RobotSpec

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
"""Files per chunk directory (LeRobot's default): file index 0..999, then the next chunk."""
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
MODALITY_PATH = "meta/modality.json"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"

STATE = "observation.state"
ACTION = "action"
RGB = "observation.images.head_rgb"
DEPTH = "observation.images.head_depth"
TIMESTAMP_S = "xbg.timestamp_s"
SEGMENT = "xbg.segment"
DEFAULT_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")
"""The five columns LeRobot adds to every dataset."""
EPISODE_ID_COLUMN = "xbg/episode_id"
META_COLUMN = "xbg/meta"
"""Episode-row columns of an xbg export: the episode's id and its ``meta.json`` (provenance,
scene, sync report) as a JSON string."""
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def chunk_file(file_number: int) -> tuple[int, int]:
    """The n-th file of a kind (0, 1, ...) -> ``(chunk_index, file_index)``."""
    return divmod(file_number, CHUNKS_SIZE)


def value_name(xbg_name: str) -> str:
    """A state or target name of ``RobotSpec`` as a LeRobot value name: ``joint_pos/neck_pitch``
    -> ``joint_pos.neck_pitch`` (LeRobot flattens keys with "/")."""
    return xbg_name.replace("/", ".")


def state_value_names(spec: RobotSpec) -> list[str]:
    return [value_name(n) for n in spec.state_names]


def action_value_names(spec: RobotSpec) -> list[str]:
    return [value_name(n) for n in spec.target_names]


def body_part(joint: str) -> str:
    """The modality slice a joint belongs to: head, torso, left_arm or right_arm."""
    if joint.startswith(("neck_", "camera_")):
        return "head"
    if joint.startswith("torso_"):
        return "torso"
    if joint.startswith("l_"):
        return "left_arm"
    if joint.startswith("r_"):
        return "right_arm"
    raise ValueError(f"joint {joint!r} belongs to no body part")


def modality(spec: RobotSpec) -> dict[str, Any]:
    """GR00T's ``meta/modality.json``: ``[start, end)`` slices of ``observation.state`` and
    ``action`` by body part, each with its value names (ami-iit's ergoCub loader reads them).
    XBG's 21 joints have no fingers, so there is no hand slice; the wrists are in the arms."""

    def slices(names: list[str], parts: list[str]) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for i, (name, part) in enumerate(zip(names, parts, strict=True)):
            if part in out and out[part]["end"] != i:
                raise ValueError(f"{spec.name}: the {part} values are not contiguous")
            entry = out.setdefault(part, {"start": i, "end": i, "names": []})
            entry["end"] = i + 1
            entry["names"].append(name)
        return out

    joint_parts = [body_part(j) for j in spec.joint_names]
    state_names, action_names = state_value_names(spec), action_value_names(spec)
    state_parts = ["arm_currents"] * spec.n_currents + joint_parts + ["walking"] * spec.n_walk
    action_parts = joint_parts + ["walking"] * spec.n_walk
    return {
        "state": slices(state_names, state_parts),
        "action": slices(action_names, action_parts),
        "video": {"head_rgb": {"original_key": RGB}},
    }


_VALUE_REF = re.compile(r"^(?P<feature>[^\[\]]+)\[(?P<value>[^\[\]]+)\]$")


@dataclass(frozen=True, kw_only=True)
class Mapping:
    """Where xbg's fields are in a LeRobot dataset (``xbg ingest --format lerobot --mapping``).

    ``values`` maps every ``RobotSpec.state_names`` entry to ``"FEATURE[VALUE]"`` (a value name
    from ``info.json``'s ``names``, or an index) or to None: no such value, stored as 0 and
    recorded in the episode's provenance (a dataset without motor currents). ``depth_scale_mm``
    converts the depth image's unit to millimetres (1 for mm, 1000 for metres); ``tasks`` maps
    task strings to behaviour names (a task that is itself a behaviour name maps to it).
    The default is xbg's own layout (``default_mapping``); a mapping file (JSON or YAML) with
    some of these keys overrides the default's.
    """

    rgb: str = RGB
    depth: str = DEPTH
    depth_scale_mm: float = 1.0
    values: dict[str, str | None] = field(default_factory=dict)
    tasks: dict[str, str] = field(default_factory=dict)
    timestamp_s: str | None = TIMESTAMP_S
    segment: str | None = SEGMENT

    def value_ref(self, xbg_name: str) -> tuple[str, str] | None:
        """``(feature, value)`` of one state name; None where the mapping says it is absent."""
        ref = self.values[xbg_name]
        if ref is None:
            return None
        match = _VALUE_REF.match(ref)
        if match is None:
            raise DataError(f"mapping of {xbg_name!r} is {ref!r}, expected FEATURE[VALUE]", field=xbg_name)
        return match["feature"], match["value"]


def default_mapping(spec: RobotSpec) -> Mapping:
    """xbg's own export layout: every state value from ``observation.state`` by name."""
    return Mapping(values={n: f"{STATE}[{value_name(n)}]" for n in spec.state_names})


def load_mapping(path: Path, spec: RobotSpec) -> Mapping:
    """A mapping file over ``default_mapping(spec)``; unknown keys and names are refused."""
    import yaml

    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise DataError(f"unreadable mapping file ({exc})", source=str(path)) from None
    if not isinstance(raw, dict):
        raise DataError("a mapping file is a JSON or YAML object", source=str(path))
    base = default_mapping(spec)
    known = set(Mapping.__dataclass_fields__)
    unknown = set(raw) - known
    if unknown:
        raise DataError(f"unknown keys {sorted(unknown)}; known: {sorted(known)}", source=str(path))
    values = dict(base.values)
    for name, ref in (raw.get("values") or {}).items():
        if name not in values:
            raise DataError(f"{name!r} is not a state value of {spec.name}; known: {', '.join(values)}", source=str(path))
        values[name] = None if ref is None else str(ref)
    settings = {k: raw[k] for k in ("rgb", "depth", "timestamp_s", "segment") if k in raw}
    return replace(base, values=values, tasks=dict(raw.get("tasks") or {}),
                   depth_scale_mm=float(raw.get("depth_scale_mm", 1.0)), **settings)


def require_extra() -> None:
    """Raise a clear error where pyarrow or PyAV, which the format needs, is not installed."""
    import importlib.util

    missing = [name for name in ("pyarrow", "av") if importlib.util.find_spec(name) is None]
    if missing:
        raise XbgError(f"LeRobot datasets need {' and '.join(missing)}: pip install 'xbg[lerobot]'")


def read_json(root: Path, rel: str) -> Any:
    """``root/rel`` parsed; a DataError naming the file when it is missing or not JSON."""
    path = Path(root) / rel
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"missing {rel}: not a LeRobot v3 dataset", source=str(path)) from None
    except (OSError, ValueError) as exc:
        raise DataError(f"unreadable ({exc})", source=str(path)) from None
