"""``xbg ingest LOG_DIR OUT_DATASET``: robot-logger recordings (or a LeRobot v3.0 dataset) -> episodes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from xbg.cli.arguments import COUNT, IMAGE_SIZE
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.robot import ROBOTS
from xbg.spec.timing import TIMING

if TYPE_CHECKING:
    from xbg.ingest.ingest import IngestResult


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "ingest",
        help="ingest bipedal-locomotion-framework robot-logger recordings (or a LeRobot v3.0 dataset) into an episode dataset",
        description="Each selection (each LeRobot episode) becomes one episode; a bad one is rejected by name and the "
        "others are still written. Exit status 1 if any was rejected.",
    )
    p.add_argument("log_dir", type=Path, help="folder of <rec>/<rec>.mat recordings (or one recording); "
                   "with --format lerobot, the LeRobot dataset directory")
    p.add_argument("--format", choices=["robot-logger", "lerobot"], default="robot-logger",
                   help="what LOG_DIR holds (default %(default)s); lerobot needs pip install 'xbg[lerobot]'")
    p.add_argument("--mapping", type=Path, help="lerobot: JSON or YAML file saying where xbg's state values, cameras and "
                   "clock are (xbg.lerobot.layout.Mapping); default: xbg's own export layout")
    p.add_argument("out", type=Path, help="output dataset directory (created or appended to)")
    p.add_argument("--record", action="append", default=[], metavar="NAME@START@END[:BEHAVIOUR]",
                   help="record selection in seconds (repeatable); default: every recording, whole")
    p.add_argument("--records", type=Path, help="YAML list of {record: NAME@START@END, behaviour: ...}")
    p.add_argument("--behaviour", choices=BEHAVIOURS, help="behaviour label for selections that do not name one")
    p.add_argument("--robot", choices=ROBOTS, help="robot spec (default ergocub; with --format lerobot, the dataset's "
                   "robot_type where it is one of these)")
    p.add_argument("--image-size", type=IMAGE_SIZE, default=TIMING.image_size, help="stored image size in px (default %(default)s)")
    p.add_argument("--state-sampling", choices=["interpolate", "latest"], default="interpolate",
                   help="joint state at each frame time: linear interpolation or latest sample")
    p.add_argument("--walk-before-first", choices=["zero", "drop"], default="zero",
                   help="frames before the first walking-goal sample: zero-filled or dropped (reference)")
    p.add_argument("--workers", type=COUNT, default=2, help="PNG decoding processes (1 = none)")
    p.add_argument("--allow-no-walk-goal", action="store_true",
                   help="accept recordings without the walking-goal channel (joypad), their walking goal all zeros "
                        "(arm-only logs); refused otherwise")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from xbg.ingest.convert import IngestConfig
    from xbg.ingest.ingest import ingest
    from xbg.ingest.records import RecordSelection, load_records_file
    from xbg.ingest.sync import SyncConfig
    from xbg.spec.errors import XbgError
    from xbg.spec.robot import robot_spec

    if args.format == "lerobot":
        from xbg.lerobot.layout import require_extra

        require_extra()
        return _run_lerobot(args)
    try:
        selections = [RecordSelection.parse(r, behaviour=args.behaviour) for r in args.record]
        if args.records:
            selections += load_records_file(args.records)
        selections = [s if s.behaviour else replace(s, behaviour=args.behaviour) for s in selections]
        config = IngestConfig(
            sync=SyncConfig(state_sampling=args.state_sampling, walk_before_first=args.walk_before_first),
            workers=args.workers, allow_no_walk_goal=args.allow_no_walk_goal,
        )
        result = ingest(
            args.log_dir, args.out, spec=robot_spec(args.robot or "ergocub"), selections=selections or None,
            image_size=args.image_size, config=config, behaviour=args.behaviour,
            on_episode=lambda ep, status: print(f"{ep}: {status}", flush=True),
        )  # fmt: skip
    except XbgError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _summary(result, args.out)


def _run_lerobot(args: argparse.Namespace) -> int:
    from xbg.lerobot.layout import INFO_PATH, default_mapping, load_mapping, read_json
    from xbg.lerobot.load import import_lerobot
    from xbg.spec.robot import robot_spec

    robot_type = read_json(args.log_dir, INFO_PATH).get("robot_type")
    spec = robot_spec(args.robot or (robot_type if robot_type in ROBOTS else "ergocub"))
    mapping = load_mapping(args.mapping, spec) if args.mapping else default_mapping(spec)
    result = import_lerobot(args.log_dir, args.out, spec=spec, mapping=mapping, image_size=args.image_size,
                            on_episode=lambda ep, status: print(f"{ep}: {status}", flush=True))  # fmt: skip
    return _summary(result, args.out)


def _summary(result: IngestResult, out: Path) -> int:
    """Print what was written, kept and rejected; the exit code (1 if anything was rejected)."""
    kept = f", {len(result.kept)} kept from an earlier run" if result.kept else ""
    print(f"{len(result.written)} episode(s) written to {out}{kept}, {len(result.rejected)} rejected")
    for ep, reason in result.rejected.items():
        print(f"rejected {ep}: {reason}", file=sys.stderr)
    return 0 if result.ok else 1
