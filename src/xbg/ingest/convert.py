"""One recording selection -> one validated episode on disk.

Order matters for train/deploy consistency: the current filter runs over the whole 100 Hz
recording (state carried across it) before synchronisation and before the record's time
range is cut, exactly as the reference filters before ``merge_asof``.
"""

from __future__ import annotations

from collections.abc import Iterator
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from xbg.dataset.atomic import sha256_file
from xbg.dataset.image import resize_crop_depth, resize_crop_rgb
from xbg.dataset.writer import EpisodeWriter
from xbg.ingest import blf_layout as L
from xbg.ingest.blf_reader import Recording, open_recording
from xbg.ingest.records import RecordSelection
from xbg.ingest.sync import SyncConfig, Synced, check_increasing, segments, sync_to_camera
from xbg.spec.behaviours import behaviour_id
from xbg.spec.current_filter import CausalLowpass
from xbg.spec.errors import DataError
from xbg.spec.process import die_with_parent
from xbg.spec.robot import RobotSpec

CHUNK_FRAMES = 50


@dataclass(frozen=True, kw_only=True)
class IngestConfig:
    sync: SyncConfig = SyncConfig()
    limit_tolerance_rad: float = 0.05
    """Measured joints may exceed the spec limits by this much (calibration, overshoot)."""
    workers: int = 2
    """Processes decoding PNGs (1 = decode in this process)."""
    allow_no_walk_goal: bool = False
    """Accept a recording without the walking-goal channel (``joypad``), its walking goal all
    zeros: an arm-only log. Refused by default, since a walking demonstration without it
    teaches standing still."""


def _read_rgb(path: Path, source: str, frame: int) -> np.ndarray:
    try:
        with Image.open(path) as img:
            if img.mode != "RGB":
                raise DataError(f"expected an 8-bit RGB PNG, got mode {img.mode}", source=source, frame=frame, field="rgb")
            return np.asarray(img)
    except FileNotFoundError:
        raise DataError(f"missing image {path.name}", source=source, frame=frame, field="rgb") from None
    except OSError as exc:
        raise DataError(f"unreadable image {path.name} ({exc})", source=source, frame=frame, field="rgb") from exc


def _read_depth(path: Path, source: str, frame: int) -> np.ndarray:
    try:
        with Image.open(path) as img:
            if img.mode not in ("I;16", "I"):
                raise DataError(f"expected a 16-bit depth PNG (mm), got mode {img.mode}", source=source, frame=frame, field="depth")
            arr = np.asarray(img)
    except FileNotFoundError:
        raise DataError(f"missing image {path.name}", source=source, frame=frame, field="depth") from None
    except OSError as exc:
        raise DataError(f"unreadable image {path.name} ({exc})", source=source, frame=frame, field="depth") from exc
    return arr.astype(np.uint16)


def _select_range(synced: Synced, sel: RecordSelection, t0: float) -> np.ndarray:
    rel = synced.timestamp_s - t0
    mask = np.ones(len(rel), bool)
    if sel.start_s is not None:
        mask &= rel >= sel.start_s
    if sel.end_s is not None:
        mask &= rel <= sel.end_s
    return mask


def _check_state(synced: Synced, spec: RobotSpec, tol: float, source: str) -> None:
    lo, hi = spec.limits_rad()
    out = (synced.joint_pos < lo - tol) | (synced.joint_pos > hi + tol)
    if out.any():
        r, c = np.argwhere(out)[0]
        raise DataError(
            f"{spec.joint_names[c]} = {synced.joint_pos[r, c]:.3f} rad outside limits "
            f"[{lo[c]:.3f}, {hi[c]:.3f}] (+-{tol} rad)",
            source=source, frame=int(synced.frame[r]), field="joint_pos_rad",
        )  # fmt: skip
    if (np.abs(synced.walk) > 1.0 + 1e-6).any():
        r = int(np.argwhere(np.abs(synced.walk) > 1.0 + 1e-6)[0, 0])
        raise DataError("walking goal outside [-1, 1]", source=source, frame=int(synced.frame[r]), field="walk_goal")


def synchronise(rec: Recording, spec: RobotSpec, config: IngestConfig) -> Synced:
    """Channels -> filtered, synchronised state on the camera clock (no images yet)."""
    source = str(rec.mat_path)
    pos = rec.channel(L.JOINT_POSITIONS)
    cur = rec.channel(L.MOTOR_CURRENTS)
    cam = rec.channel(L.CAMERA_RGB)
    check_increasing(pos.timestamps_s, source=source, field_name=L.JOINT_POSITIONS)
    check_increasing(cur.timestamps_s, source=source, field_name=L.MOTOR_CURRENTS)
    check_increasing(cam.timestamps_s, source=source, field_name=L.CAMERA_RGB, allow_equal=True)
    if not np.array_equal(pos.timestamps_s, cur.timestamps_s):
        raise DataError("joint positions and motor currents have different time bases", source=source, field=L.MOTOR_CURRENTS)
    if L.CAMERA_DEPTH in rec.channels:
        depth_t = rec.channels[L.CAMERA_DEPTH].timestamps_s
        if len(depth_t) != len(cam.timestamps_s):
            raise DataError(
                f"{len(depth_t)} depth timestamps but {len(cam.timestamps_s)} RGB timestamps",
                source=source, field=L.CAMERA_DEPTH,
            )  # fmt: skip
    q = pos.columns(spec.joint_names, source=source)
    currents_raw = cur.columns(spec.current_joints, source=source)
    walk_ch = rec.channels.get(L.WALK_GOAL)
    if walk_ch is None and not config.allow_no_walk_goal:
        raise DataError(f"no walking-goal channel {L.WALK_GOAL!r}: every frame would record standing still. For a log "
                        "without walking, ingest with --allow-no-walk-goal", source=source, field=L.WALK_GOAL)  # fmt: skip
    walk_t = walk = None
    if walk_ch is not None:
        check_increasing(walk_ch.timestamps_s, source=source, field_name=L.WALK_GOAL)
        if walk_ch.data.shape[1] != 3:
            raise DataError(f"expected 3 walking-goal values, got {walk_ch.data.shape[1]}", source=source, field=L.WALK_GOAL)
        walk_t, walk = walk_ch.timestamps_s, walk_ch.data
    # Any non-finite sample of a used column rejects the recording, even one that no frame
    # would interpolate from: the filter state would carry it forward, and it means the log
    # is broken there.
    used = [(pos, q, spec.joint_names), (cur, currents_raw, spec.current_joints)]
    if walk_ch is not None:
        used.append((walk_ch, walk_ch.data, spec.walk_names))
    for ch, values, names in used:
        bad = ~np.isfinite(values)
        if bad.any():
            r, c = (int(v) for v in np.argwhere(bad)[0])
            frame = int(np.searchsorted(cam.timestamps_s, ch.timestamps_s[r]))
            raise DataError(
                f"NaN or Inf in {ch.path}/{names[c]} at state sample {r} (t = {ch.timestamps_s[r]:.3f} s)",
                source=source, frame=frame, field=ch.path,
            )  # fmt: skip
    currents = CausalLowpass(spec.n_currents).filter(currents_raw)
    return sync_to_camera(
        camera_t=cam.timestamps_s, state_t=pos.timestamps_s, joint_pos=q, current=currents,
        walk_t=walk_t, walk=walk, config=config.sync, source=source,
    )  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class _FrameLoader:
    """Decode + resize one frame pair; picklable so worker processes can run it."""

    rgb_dir: Path
    depth_dir: Path
    expected: tuple[int, ...]
    first: int
    size: int
    source: str

    def __call__(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        rgb = _read_rgb(self.rgb_dir / L.image_name(k), self.source, k)
        depth = _read_depth(self.depth_dir / L.image_name(k), self.source, k)
        if rgb.shape != self.expected:
            raise DataError(f"RGB shape {rgb.shape}, expected {self.expected} like frame {self.first}",
                            source=self.source, frame=k, field="rgb")  # fmt: skip
        if depth.shape != self.expected[:2]:
            raise DataError(f"depth shape {depth.shape}, expected {self.expected[:2]} (aligned to RGB)",
                            source=self.source, frame=k, field="depth")  # fmt: skip
        return resize_crop_rgb(rgb, self.size), resize_crop_depth(depth, self.size)


def _frames(rec: Recording, frames: np.ndarray, size: int, workers: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(rgb (n, s, s, 3), depth (n, s, s)) chunks in frame order.

    PNG decoding dominates ingestion and scales with processes, not threads (measured: two
    threads gave 1.2x), so ``workers > 1`` decodes in that many forked processes while this
    one writes; the next chunk is always decoding while the caller writes the current one.
    Every frame must have the shape of the first one (RGB (H, W, 3), depth (H, W)).
    """
    source = str(rec.directory)
    k0 = int(frames[0])
    load = _FrameLoader(rgb_dir=rec.rgb_dir, depth_dir=rec.depth_dir, first=k0, size=size, source=source,
                        expected=_read_rgb(rec.rgb_dir / L.image_name(k0), source, k0).shape)  # fmt: skip
    chunks = [[int(k) for k in frames[s : s + CHUNK_FRAMES]] for s in range(0, len(frames), CHUNK_FRAMES)]
    if workers <= 1:
        for ks in chunks:
            done = [load(k) for k in ks]
            yield np.stack([o[0] for o in done]), np.stack([o[1] for o in done])
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"),
                             initializer=die_with_parent) as pool:  # fmt: skip
        pending = [pool.submit(load, k) for k in chunks[0]]
        for i in range(len(chunks)):
            done = [f.result() for f in pending]
            pending = [pool.submit(load, k) for k in chunks[i + 1]] if i + 1 < len(chunks) else []
            yield np.stack([o[0] for o in done]), np.stack([o[1] for o in done])


def ingest_selection(
    sel: RecordSelection, log_dir: Path, out_root: Path, spec: RobotSpec, image_size: int, config: IngestConfig
) -> dict[str, object]:
    """Write one episode; returns its sync report. Raises DataError (episode rejected)."""
    rec_dir = Path(log_dir) / sel.name
    rec = open_recording(rec_dir)
    for folder in (rec.rgb_dir, rec.depth_dir):
        if not folder.is_dir():
            raise DataError("missing image folder", source=str(folder))
    synced = synchronise(rec, spec, config)
    t0 = float(rec.channel(L.CAMERA_RGB).timestamps_s[0])
    mask = _select_range(synced, sel, t0)
    if not mask.any():
        raise DataError(f"no frames in the selected range {sel.start_s}..{sel.end_s} s", source=str(rec.mat_path))
    # A frame whose PNG is missing in either folder is dropped, reported, and splits the
    # segment; the rest of the recording is kept.
    files = {folder: set(p.name for p in folder.iterdir()) for folder in (rec.rgb_dir, rec.depth_dir)}
    has_images = np.array([all(L.image_name(int(k)) in names for names in files.values()) for k in synced.frame])
    missing = [int(k) for k in synced.frame[mask & ~has_images]]
    mask &= has_images
    if not mask.any():
        raise DataError("no frame of the selection has both its RGB and depth PNG", source=str(rec.directory))
    for name in ("frame", "timestamp_s", "joint_pos", "current", "walk"):
        setattr(synced, name, getattr(synced, name)[mask])
    synced.segment = segments(synced.frame, synced.timestamp_s, config.sync)
    _check_state(synced, spec, config.limit_tolerance_rad, str(rec.mat_path))

    n_png = {folder.name: len(names) for folder, names in files.items()}
    n_cam = len(rec.channel(L.CAMERA_RGB).timestamps_s)
    report = dict(synced.report)
    report.update({
        "frames_written": int(len(synced.frame)),
        "first_frame": int(synced.frame[0]), "last_frame": int(synced.frame[-1]),
        "png_files": n_png,
        "missing_images": missing,
        "frames_dropped": int(
            len(synced.report["duplicated_frames"]) + synced.report["frames_outside_state_range"]
            + synced.report["frames_in_state_gaps"] + synced.report["frames_dropped_before_first_walk_goal"]
            + len(missing)
        ),
        "extra_png_files": {k: max(0, v - n_cam) for k, v in n_png.items()},
        "segments": int(synced.segment[-1] + 1),
    })  # fmt: skip
    meta = {
        "behaviour": sel.behaviour or "unknown",
        "source": {"kind": "blf", "recording": sel.name, "selection": sel.episode_id,
                   "mat_file": str(rec.mat_path.resolve()), "mat_sha256": sha256_file(rec.mat_path)},
        "sync_report": report,
    }  # fmt: skip
    bid = np.int16(behaviour_id(sel.behaviour))
    with EpisodeWriter(out_root, sel.episode_id, spec=spec, meta=meta) as writer:
        start = 0
        for rgb, depth in _frames(rec, synced.frame, image_size, config.workers):
            n = len(rgb)
            sl = slice(start, start + n)
            writer.append_many({
                "timestamp_s": synced.timestamp_s[sl], "rgb": rgb, "depth_mm": depth,
                "joint_pos_rad": synced.joint_pos[sl], "motor_current": synced.current[sl],
                "walk_goal": synced.walk[sl], "behaviour_id": np.full(n, bid, np.int16),
                "segment": synced.segment[sl],
            })  # fmt: skip
            start += n
    return report
