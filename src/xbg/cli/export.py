"""``xbg export lerobot DATASET OUT``: an episode dataset as a LeRobotDataset v3.0 directory."""

from __future__ import annotations

import argparse
from pathlib import Path

from xbg.cli.arguments import COUNT, whole


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("export", help="write an episode dataset in another format")
    formats = p.add_subparsers(dest="export_format", required=True, metavar="FORMAT")
    lr = formats.add_parser(
        "lerobot", help="LeRobotDataset v3.0 (parquet, H.264 RGB, 16-bit PNG depth, stats, GR00T modality.json)",
        description="Every episode of DATASET, in id order, into the new directory OUT (written beside it and "
        "renamed when complete). Needs the lerobot extra: pip install 'xbg[lerobot]'.",
    )  # fmt: skip
    lr.add_argument("dataset", type=Path, help="xbg episode dataset")
    lr.add_argument("out", type=Path, help="output directory (must not exist)")
    lr.add_argument("--episodes-per-file", type=COUNT, default=20, help="episodes per data and video file (default %(default)s)")
    lr.add_argument("--crf", type=whole(0, 51), default=18, help="x264 quality of the RGB video, 0-51, lower is better (default %(default)s)")
    lr.add_argument("--workers", type=COUNT, default=1, help="processes writing files side by side (default %(default)s)")
    lr.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.lerobot.export import ExportConfig, export_lerobot
    from xbg.lerobot.layout import require_extra

    require_extra()
    config = ExportConfig(episodes_per_file=args.episodes_per_file, crf=args.crf, workers=args.workers)
    summary = export_lerobot(args.dataset, args.out, config=config)
    print(f"wrote {summary['out']}: {summary['episodes']} episodes, {summary['frames']} frames in {summary['files']} "
          f"data and video file(s), tasks {', '.join(summary['tasks'])}")  # fmt: skip
    return 0
