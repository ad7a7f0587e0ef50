"""Window-loader throughput: 16-frame RGB-D training windows per second.

Measured in the same run on the same frames:
- baseline: what the reference's ``ergoCubDataset.__getitem__`` does per sample: decode 16
  RGB + 16 depth 640x480 PNGs, resize shorter side + centre crop to 224, scale;
- xbg: ``WindowDataset`` reading the ingested zarr episode (224x224 RGB uint8 + depth mm),
  single process, and through a ``DataLoader`` with 2 workers;
- the same episode rewritten with one image per chunk (the layout before
  ``IMAGE_CHUNK_FRAMES``), read by the same code: windows per second, and the time to load
  a whole episode's images (``Episode.load``, what ``in_memory`` does) in both layouts,
  median of 5 alternated loads.
Frames carry camera-like texture so PNG and zstd costs are realistic. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import zarr
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
from ingest_speed import textured_frames  # noqa: E402

from xbg.dataset import Dataset, compute_stats  # noqa: E402
from xbg.dataset.image import depth_unit, resize_crop_depth, resize_crop_rgb  # noqa: E402
from xbg.ingest import blf_layout as L  # noqa: E402
from xbg.ingest.blf_writer import write_blf_recording  # noqa: E402
from xbg.ingest.ingest import ingest  # noqa: E402
from xbg.ingest.synthetic import SyntheticLogConfig, make_recording  # noqa: E402
from xbg.spec import ERGOCUB  # noqa: E402
from xbg.windows.dataset import WindowDataset  # noqa: E402


def reference_window(rec_dir: Path, name: str, frames: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    rgbs, depths = [], []
    for k in frames:
        rgb = np.asarray(Image.open(rec_dir / L.rgb_dir(name) / L.image_name(int(k))).convert("RGB"))
        depth = np.asarray(Image.open(rec_dir / L.depth_dir(name) / L.image_name(int(k)))).astype(np.uint16)
        rgbs.append(torch.from_numpy(resize_crop_rgb(rgb)).permute(2, 0, 1).float() / 255)
        depths.append(torch.from_numpy(depth_unit(resize_crop_depth(depth)))[None])
    return torch.stack(rgbs), torch.stack(depths)


def chunk_per_frame_copy(ds: Dataset, out: Path) -> Dataset:
    """``ds`` rewritten with every image field in chunks of one frame (shards unchanged)."""
    shutil.copytree(ds.root, out)
    for ep in Dataset(out).episodes:
        group = zarr.open_group(ep.path / "frames.zarr", mode="r+")
        for name in ("rgb", "depth_mm"):
            values, old = ep.load(name), group[name]
            del group[name]
            new = group.create_array(name, shape=values.shape, chunks=(1, *values.shape[1:]), shards=old.shards,
                                     dtype=values.dtype, fill_value=0, compressors=old.compressors)  # fmt: skip
            new[:] = values
    return Dataset(out)


def load_s(ds: Dataset) -> float:
    t = time.perf_counter()
    for ep in ds.episodes:
        ep.load("rgb"), ep.load("depth_mm")
    return time.perf_counter() - t


def rate(n: int, fn) -> float:
    t = time.perf_counter()
    for i in range(n):
        fn(i)
    return n / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration-s", type=float, default=12.0)
    p.add_argument("--windows", type=int, default=60)
    args = p.parse_args()
    root = Path(tempfile.mkdtemp(prefix="xbg-window-bench-"))
    try:
        cfg = SyntheticLogConfig(duration_s=args.duration_s)
        rec = make_recording(cfg)
        rec.rgb_frame, rec.depth_frame = textured_frames(cfg.width_px, cfg.height_px, 0)
        rec_dir = write_blf_recording(root / "logs", rec)
        assert ingest(root / "logs", root / "ds", spec=ERGOCUB).ok
        ds = Dataset(root / "ds")
        wds = WindowDataset(ds, [e.episode_id for e in ds], compute_stats(ds.episodes, ERGOCUB))
        rng = np.random.default_rng(0)
        order = rng.permutation(len(wds))
        n = min(args.windows, len(wds))
        base = rate(max(4, n // 6), lambda i: reference_window(rec_dir, cfg.name, wds[int(order[i])]["frames"].numpy()))
        single = rate(n, lambda i: wds[int(order[i])])
        loader = torch.utils.data.DataLoader(wds, batch_size=8, shuffle=True, num_workers=2)
        t = time.perf_counter()
        seen = 0
        for batch in loader:
            seen += len(batch["target"])
            if seen >= 4 * n:
                break
        workers = seen / (time.perf_counter() - t)
        old_ds = chunk_per_frame_copy(ds, root / "ds_chunk_per_frame")
        old_wds = WindowDataset(old_ds, [e.episode_id for e in old_ds], compute_stats(old_ds.episodes, ERGOCUB))
        old_single = rate(n, lambda i: old_wds[int(order[i])])
        loads = [(load_s(ds), load_s(old_ds)) for _ in range(5)]  # alternated: the page cache and
        load_new, load_old = (statistics.median(x) for x in zip(*loads, strict=True))  # the VM vary
        print(json.dumps({
            "benchmark": "window_loader", "windows_in_dataset": len(wds),
            "baseline_png_windows_per_s": round(base, 2),
            "xbg_windows_per_s_1proc": round(single, 1),
            "xbg_windows_per_s_2workers": round(workers, 1),
            "frames_per_s_1proc": round(single * 16, 0),
            "speedup_1proc": round(single / base, 1),
            "chunk_per_frame_windows_per_s_1proc": round(old_single, 1),
            "speedup_vs_chunk_per_frame": round(single / old_single, 1),
            "episode_load_s": round(load_new, 3), "chunk_per_frame_episode_load_s": round(load_old, 3),
            "load_speedup_vs_chunk_per_frame": round(load_old / load_new, 1),
        }))  # fmt: skip
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
