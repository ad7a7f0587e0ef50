"""Ingestion speed of a robot-logger recording, as a multiple of real time.

Writes a synthetic BLF recording (default 60 s; ``--duration-s 600`` for the issue's
10-minute case, ~14 GB of PNGs) whose 640x480 frames carry camera-like texture (smooth
gradients + sensor noise), so PNG sizes and decode cost are realistic, then ingests it
twice in the same run: the baseline decodes frames serially in one process, the measured
run uses ``--workers`` decoding processes. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from xbg.ingest.blf_writer import write_blf_recording
from xbg.ingest.convert import IngestConfig
from xbg.ingest.ingest import ingest
from xbg.ingest.synthetic import SyntheticLogConfig, make_recording
from xbg.spec import ERGOCUB


def textured_frames(width: int, height: int, seed: int):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    base = np.stack([xx / width * 200, yy / height * 180, (xx + yy) / (width + height) * 220], -1)
    depth_base = 800 + 2500 * (yy / height) + 300 * np.sin(xx / 40)

    def rgb(k: int) -> np.ndarray:
        img = base + 30 * np.sin((xx + 7 * k) / 25)[..., None] + rng.normal(0, 3, base.shape)
        return np.clip(img, 0, 255).astype(np.uint8)

    def depth(k: int) -> np.ndarray:
        return np.clip(depth_base + 50 * np.sin(k / 10) + rng.normal(0, 4, depth_base.shape), 0, 65535).astype(np.uint16)

    return rgb, depth


def run_once(log_dir: Path, out: Path, workers: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    result = ingest(log_dir, out, spec=ERGOCUB, config=IngestConfig(workers=workers))
    elapsed = time.perf_counter() - t
    assert result.ok, result.rejected
    return elapsed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--tmp", type=Path, default=None, help="scratch directory (default: system temp)")
    args = p.parse_args()
    root = Path(tempfile.mkdtemp(dir=args.tmp, prefix="xbg-ingest-bench-"))
    try:
        cfg = SyntheticLogConfig(duration_s=args.duration_s)
        rec = make_recording(cfg)
        rec.rgb_frame, rec.depth_frame = textured_frames(cfg.width_px, cfg.height_px, 0)
        t = time.perf_counter()
        rec_dir = write_blf_recording(root / "logs", replace(rec))
        gen_s = time.perf_counter() - t
        png_mb = sum(f.stat().st_size for f in rec_dir.rglob("*.png")) / 1e6
        n_frames = len(rec.camera_timestamps_s)
        serial_s = run_once(root / "logs", root / "ds_serial", 1)
        parallel_s = run_once(root / "logs", root / "ds", args.workers)
        result = {
            "benchmark": "ingest_speed",
            "recording_s": args.duration_s,
            "frames": n_frames,
            "png_mb": round(png_mb, 1),
            "cpu_count": os.cpu_count(),
            "generate_s": round(gen_s, 1),
            "baseline_serial_s": round(serial_s, 2),
            "ingest_s": round(parallel_s, 2),
            "workers": args.workers,
            "frames_per_s": round(n_frames / parallel_s, 1),
            "realtime_factor": round(args.duration_s / parallel_s, 2),
            "baseline_realtime_factor": round(args.duration_s / serial_s, 2),
            "speedup_vs_serial": round(serial_s / parallel_s, 2),
            "target_realtime_factor": 5.0,
        }
        print(json.dumps(result))
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
