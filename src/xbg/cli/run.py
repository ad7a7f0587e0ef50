"""``xbg run``: drive the simulated or real robot from a checkpoint at 30 Hz through the gate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from xbg.runtime.gate_config import WALK_DEADBAND_ON, GateConfig
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.timing import DEFAULT_CHUNK_MIX, DEFAULT_SCHEDULE, chunk_mixes, schedule_early_s


def chunk_mix(value: str) -> str:
    """An argparse type: ``value`` if it is a ``RunnerConfig.chunk_mix`` ("mean", "mean/longest")."""
    chunk_mixes(value)
    return value


def schedule(value: str) -> str:
    """An argparse type: ``value`` if it is a ``RunnerConfig.schedule`` ("due", "now", "due-S")."""
    schedule_early_s(value)
    return value


def add_walk_filter_args(p: argparse.ArgumentParser) -> None:
    """The gate's walking filters: the walk-start rule (``GateConfig.walk_start_s`` /
    ``walk_start_threshold``) and what the dead-band applies to (``walk_deadband_on``)."""
    default = GateConfig()
    p.add_argument("--walk-start-s", type=float, default=default.walk_start_s,
                   help="start walking from standing only on a walking value >= --walk-start-threshold held "
                        "this long (default %(default)s: off, the dead-band alone as in the paper; 0.4 suits "
                        "one-output networks)")  # fmt: skip
    p.add_argument("--walk-start-threshold", type=float, default=default.walk_start_threshold,
                   help="the walking value the walk-start rule asks for, full-scale fraction (default %(default)s)")
    p.add_argument("--walk-deadband-on", choices=WALK_DEADBAND_ON, default=default.walk_deadband_on,
                   help="the walking dead-band zeroes the command while all three values are under it "
                        "(command) or each value under it (value, the paper); default %(default)s")  # fmt: skip


def gate_config(args: argparse.Namespace) -> GateConfig:
    """The gate's settings the command line chose (its walking filters; the rest defaults)."""
    return GateConfig(walk_start_s=args.walk_start_s, walk_start_threshold=args.walk_start_threshold,
                      walk_deadband_on=args.walk_deadband_on)


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("run", help="run a checkpoint at 30 Hz on the simulator or on ergoCub (YARP)")
    p.add_argument("--checkpoint", type=Path, action="append", required=True,
                   help="checkpoint directory (manifest-verified); repeat to run several as one ensemble, "
                        "their outputs averaged before the gate")  # fmt: skip
    p.add_argument("--walking-checkpoint", type=Path, default=None,
                   help="send this network's walking values instead (the joints stay --checkpoint's)")
    p.add_argument("--walk-start-agree", type=float, default=None, metavar="F",
                   help="with --walking-checkpoint: start a walk from standing only when the --checkpoint's own "
                        "walking values ask for one too (some value >= F, full-scale fraction)")  # fmt: skip
    p.add_argument("--backend", choices=("sim", "yarp"), default="sim")
    p.add_argument("--robot", default=None, help="robot spec (default: icub_sim for sim, ergocub for yarp)")
    p.add_argument("--behaviour", choices=BEHAVIOURS + ("sequence",), default="handwave", help="sim scene")
    p.add_argument("--seed", type=int, default=0, help="sim scene seed")
    p.add_argument("--appearance", choices=("train", "heldout"), default="train", help="sim appearance pool")
    p.add_argument("--record", type=Path, default=None, metavar="DATASET", help="record the session into this dataset")
    p.add_argument("--episode-id", default=None, help="episode name when recording")
    p.add_argument("--duration-s", type=float, default=None, help="stop after this many seconds (default: until signalled)")
    p.add_argument("--device", default="cpu", help="torch device for the network")
    p.add_argument("--bf16", action="store_true", help="bf16 convolutions (AMX CPUs, CUDA); LSTM stays fp32")
    p.add_argument("--schedule", type=schedule, default=DEFAULT_SCHEDULE,
                   help="send each output when the time it predicts comes (due), at once (now, the authors'), or S "
                        "seconds before its time (due-S, e.g. due-0.5); default %(default)s")
    p.add_argument("--chunk-mix", type=chunk_mix, default=DEFAULT_CHUNK_MIX,
                   help="what a chunk network sends at each tick: the mean of the predictions due then, the "
                        "shortest horizon's, the longest's, recent-S (their mean, weights halving every S s of horizon), "
                        "or JOINTS/WALKING, e.g. mean/longest "
                        "(default %(default)s)")
    add_walk_filter_args(p)
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads (0: torch's default)")
    p.add_argument("--status-every-s", type=float, default=1.0, help="console status period")
    p.add_argument("--yarp-prefix", default="/xbg", help="local YARP port prefix")
    p.add_argument("--yarp-rgb-port", default="/depthCamera/rgbImage:o")
    p.add_argument("--yarp-depth-port", default="/depthCamera/depthImage:o")
    p.add_argument("--yarp-joints-port", default="/walking-coordinator/humanState:i")
    p.add_argument("--yarp-goal-port", default="/walking-coordinator/goal:i")
    p.add_argument("--yarp-channel-order", choices=("rgb", "bgr"), default="rgb",
                   help="channel order the camera pipeline publishes (converted to RGB)")  # fmt: skip
    p.set_defaults(func=run)


def _stdin_arm_request() -> bool:
    """True when the operator typed a line containing "arm" (non-blocking; TTY only)."""
    import select

    if not sys.stdin.isatty():
        return False
    ready, _, _ = select.select([sys.stdin], [], [], 0.0)
    return bool(ready) and "arm" in sys.stdin.readline().lower()


def run(args: argparse.Namespace) -> int:
    import logging

    from xbg.runtime.loop import LoopConfig
    from xbg.runtime.session import SessionConfig, run_session
    from xbg.runtime.stop import StopFlag, stop_on_signals
    from xbg.runtime.yarp_backend import YarpConfig
    from xbg.spec.errors import XbgError

    if args.walk_start_agree is not None and args.walking_checkpoint is None:
        print("xbg run --walk-start-agree needs --walking-checkpoint")
        return 2
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    config = SessionConfig(
        checkpoint=tuple(args.checkpoint), walking_checkpoint=args.walking_checkpoint,
        walk_start_agree=args.walk_start_agree, backend=args.backend, robot=args.robot, behaviour=args.behaviour,
        seed=args.seed, appearance=args.appearance, record=args.record, episode_id=args.episode_id,
        device=args.device, bf16=args.bf16, schedule=args.schedule, chunk_mix=args.chunk_mix, torch_threads=args.threads or None,
        gate=gate_config(args),
        loop=LoopConfig(duration_s=args.duration_s, status_every_s=args.status_every_s),
        yarp=YarpConfig(local_prefix=args.yarp_prefix, rgb_port=args.yarp_rgb_port, depth_port=args.yarp_depth_port,
                        joints_port=args.yarp_joints_port, goal_port=args.yarp_goal_port,
                        channel_order=args.yarp_channel_order),
    )  # fmt: skip
    flag = StopFlag()
    with stop_on_signals(flag):
        try:
            walking = f", walking from {args.walking_checkpoint}" if args.walking_checkpoint else ""
            print(f"xbg run: {args.backend} backend, checkpoint {' + '.join(map(str, args.checkpoint))}{walking}; "
                  "Ctrl-C stops (zero walk + hold)", flush=True)
            report = run_session(config, stop=flag, status=lambda line: print(line, flush=True), arm_request=_stdin_arm_request)
        except XbgError as exc:
            print(f"xbg run: refusing to start: {exc}", file=sys.stderr)
            return 2
    summary = {"ticks": report.ticks, "stop_reason": report.stop_reason, "commands": report.commands,
               "modes": report.modes, "interventions": report.counters, "timing": report.timing, "episode": report.episode}  # fmt: skip
    print(json.dumps(summary), flush=True)
    return 0
