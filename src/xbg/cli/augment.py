"""``xbg augment-preview DATASET OUT.png``: a grid of augmented frames from the first episode."""

from __future__ import annotations

import argparse

from xbg.cli.arguments import COUNT, FRACTION, NONNEGATIVE


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("augment-preview", help="write a PNG grid of augmented RGB frames")
    p.add_argument("dataset", help="episode dataset directory")
    p.add_argument("out", help="output PNG")
    p.add_argument("--frames", type=COUNT, default=8, help="frames spread over the first episode (columns)")
    p.add_argument("--rows", type=COUNT, default=4, help="augmented draws (rows below the originals)")
    p.add_argument("--per", choices=["frame", "window"], default="frame", help="one draw per frame or per window")
    p.add_argument("--p", type=FRACTION, default=1.0,
                   help="probability a frame is augmented (training uses 0.3; 1.0 shows a transform everywhere)")
    p.add_argument("--seed", type=NONNEGATIVE, default=0)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.train.augment import AugmentConfig
    from xbg.train.preview import write_preview

    out = write_preview(args.dataset, args.out, n_frames=args.frames, rows=args.rows, seed=args.seed,
                        config=AugmentConfig(enabled=True, p=args.p, per=args.per))
    print(f"wrote {out}: originals in the first row, {args.rows} augmented draws below")
    return 0
