"""``xbg run``: drive the simulated or real robot with a policy file at 30 Hz through the gate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from xbg.cli.arguments import COUNT, NONNEGATIVE, POSITIVE, device
from xbg.spec.behaviours import SCENE_TYPES
from xbg.spec.robot import ROBOTS


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("run", help="run a policy file at 30 Hz on the simulator or on ergoCub (YARP)")
    p.add_argument("--policy", type=Path, required=True,
                   help="policy file (policy.json, written by xbg train / xbg demo / xbg policy), or a directory "
                        "holding one: the networks, schedule and gate settings that xbg eval --policy measured")  # fmt: skip
    p.add_argument("--backend", choices=("sim", "yarp"), default="sim")
    p.add_argument("--robot", default=None, choices=ROBOTS, help="robot spec (default: icub_sim for sim, ergocub for yarp)")
    p.add_argument("--behaviour", choices=SCENE_TYPES, default="handwave", help="sim scene")
    p.add_argument("--seed", type=NONNEGATIVE, default=0, help="sim scene seed")
    p.add_argument("--appearance", choices=("train", "heldout"), default="train", help="sim appearance pool")
    p.add_argument("--record", type=Path, default=None, metavar="DATASET", help="record the session into this dataset")
    p.add_argument("--episode-id", default=None, help="episode name when recording")
    p.add_argument("--duration-s", type=POSITIVE, default=None,
                   help="stop after this many seconds, simulated time on the sim backend (default: until signalled)")
    p.add_argument("--device", default="cpu", type=device, help="torch device for the network (cpu, cuda, cuda:N)")
    p.add_argument("--threads", type=COUNT, default=1, help="torch intra-op threads (0: torch's default)")
    p.add_argument("--status-every-s", type=POSITIVE, default=1.0, help="console status period")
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

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    config = SessionConfig(
        policy=args.policy, backend=args.backend, robot=args.robot, behaviour=args.behaviour, seed=args.seed,
        appearance=args.appearance, record=args.record, episode_id=args.episode_id, device=args.device,
        torch_threads=args.threads or None,
        loop=LoopConfig(duration_s=args.duration_s, status_every_s=args.status_every_s),
        yarp=YarpConfig(local_prefix=args.yarp_prefix, rgb_port=args.yarp_rgb_port, depth_port=args.yarp_depth_port,
                        joints_port=args.yarp_joints_port, goal_port=args.yarp_goal_port,
                        channel_order=args.yarp_channel_order),
    )  # fmt: skip
    flag = StopFlag()
    with stop_on_signals(flag):
        try:
            print(f"xbg run: {args.backend} backend, policy {args.policy}; Ctrl-C stops (zero walk + hold)", flush=True)
            report = run_session(config, stop=flag, status=lambda line: print(line, flush=True), arm_request=_stdin_arm_request)
        except XbgError as exc:
            print(f"xbg run: refusing to start: {exc}", file=sys.stderr)
            return 2
    summary = {"ticks": report.ticks, "stop_reason": report.stop_reason, "commands": report.commands,
               "modes": report.modes, "interventions": report.counters, "timing": report.timing, "episode": report.episode}  # fmt: skip
    print(json.dumps(summary), flush=True)
    if report.recording_error is not None:  # the session ran; its recording did not all make it
        kept = f"the frames before it are kept in {report.episode}" if report.episode else "nothing was kept"
        print(f"xbg run: the recording failed ({report.recording_error}); {kept}", file=sys.stderr)
        return 1
    return 0
