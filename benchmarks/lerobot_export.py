"""LeRobot v3.0 export and import against reading the dataset, in the same run.

Baseline: reading every field of every episode of an xbg dataset (``Episode.load``, one
process), what any consumer of the data pays. Then ``export_lerobot`` with 1 and ``--workers``
processes, and ``import_lerobot`` of the result back into episodes, checked: joints, currents,
walking goals, depth, clock, segments and behaviours bit for bit, RGB as PSNR (H.264, yuv420p,
crf 18). Target: export at most 2x the read time.

    python benchmarks/lerobot_export.py [DATASET] [--workers 2]   # default: demo_out/dataset

Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from xbg.dataset import Dataset
from xbg.lerobot.export import ExportConfig, export_lerobot
from xbg.lerobot.load import import_lerobot

FIELDS = ("rgb", "depth_mm", "joint_pos_rad", "motor_current", "walk_goal", "timestamp_s", "behaviour_id", "segment")
EXACT = FIELDS[1:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, nargs="?", default=Path("demo_out/dataset"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    dataset = Dataset(args.dataset)
    frames = sum(e.n_frames for e in dataset.episodes)
    t = time.perf_counter()
    for episode in dataset.episodes:
        for name in FIELDS:
            episode.load(name)
    read_s = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        times = {}
        for workers in (1, args.workers):
            out = Path(tmp) / f"v3-{workers}"
            t = time.perf_counter()
            export_lerobot(args.dataset, out, config=ExportConfig(workers=workers))
            times[workers] = time.perf_counter() - t
        size_mb = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6
        t = time.perf_counter()
        result = import_lerobot(out, Path(tmp) / "back", spec=dataset.spec, image_size=dataset.image_size)
        import_s = time.perf_counter() - t
        back = Dataset(Path(tmp) / "back")
        exact = all(np.array_equal(a.load(n), b.load(n)) for a, b in zip(dataset.episodes, back.episodes, strict=True) for n in EXACT)
        sq_err = sum(float(np.sum((a.load("rgb").astype(np.float64) - b.load("rgb")) ** 2))
                     for a, b in zip(dataset.episodes, back.episodes, strict=True))  # fmt: skip
        psnr = 10 * np.log10(255**2 / (sq_err / (frames * dataset.image_size**2 * 3)))
        shutil.rmtree(out)
    figures = {
        "episodes": len(dataset), "frames": frames, "image_px": dataset.image_size,
        "read_s": round(read_s, 2), "export_s": round(times[1], 2), f"export_{args.workers}_workers_s": round(times[args.workers], 2),
        "import_s": round(import_s, 2), "export_over_read": round(times[1] / read_s, 2),
        f"export_{args.workers}_workers_over_read": round(times[args.workers] / read_s, 2),
        "export_mb": round(size_mb, 1), "imported": len(result.written), "rejected": len(result.rejected),
        "exact_fields": exact, "rgb_psnr_db": round(float(psnr), 2),
    }  # fmt: skip
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
