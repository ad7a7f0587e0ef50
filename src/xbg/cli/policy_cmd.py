"""``xbg policy``: write a policy file from checkpoints, or check and show one."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from xbg.cli.arguments import COUNT, FRACTION
from xbg.runtime.gate_config import WALK_DEADBAND_ON, GateConfig
from xbg.spec.timing import SCHEDULES


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("policy", help="write a policy file (networks, schedule, gate) or verify and show one")
    p.add_argument("--show", type=Path, default=None, metavar="FILE",
                   help="verify FILE (every checkpoint's sha256) and print it with its own sha256")  # fmt: skip
    p.add_argument("--checkpoint", type=Path, nargs="+", default=None, metavar="DIR",
                   help="the network's checkpoint directory; several: an ensemble sending the mean of their outputs "
                        "(networks trained the same way, e.g. other seeds)")  # fmt: skip
    p.add_argument("--walking-checkpoint", type=Path, default=None,
                   help="send this network's walking values instead (the joints stay --checkpoint's)")
    p.add_argument("--walk-start-agree", type=FRACTION, default=None, metavar="F",
                   help="with --walking-checkpoint: a standing robot starts a walk only when --checkpoint's own "
                        "walking values ask for one too (some value >= F, full-scale fraction)")  # fmt: skip
    p.add_argument("--schedule", choices=SCHEDULES, default="due", help="when outputs are sent (default %(default)s)")
    p.add_argument("--walk-deadband-on", choices=WALK_DEADBAND_ON, default=GateConfig().walk_deadband_on,
                   help="the gate's walking dead-band on the whole command or on each value (default %(default)s)")
    p.add_argument("--bf16", action="store_true", help="bf16 convolutions (AMX CPUs, CUDA); LSTM stays fp32")
    p.add_argument("--depth-int8", type=Path, default=None, metavar="DATASET",
                   help="run the depth CNNs in int8 on the CPU, calibrated on DATASET's frames (about 2x faster "
                        "depth branch; prints the error against fp32 on other frames of DATASET)")  # fmt: skip
    p.add_argument("--int8-frames", type=COUNT, default=256,
                   help="with --depth-int8: frames that calibrate, and as many that measure (default %(default)s)")
    p.add_argument("--out", type=Path, default=None, help="the policy file to write (e.g. RUN/policy.json)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.runtime.policy_spec import PolicySpec, load_policy
    from xbg.spec.errors import XbgError

    try:
        if args.show is not None:
            loaded = load_policy(args.show)
            print(json.dumps(loaded.spec.to_json(), indent=2))
            print(f"policy {loaded.path}: sha256 {loaded.sha256}; every checkpoint verified")
            return 0
        if args.checkpoint is None or args.out is None:
            print("xbg policy needs --checkpoint DIR and --out FILE (or --show FILE)")
            return 2
        spec = PolicySpec(checkpoint=args.checkpoint[0], ensemble_checkpoints=tuple(args.checkpoint[1:]),
                          walking_checkpoint=args.walking_checkpoint,
                          walk_start_agree=args.walk_start_agree, schedule=args.schedule, bf16=args.bf16,
                          gate=GateConfig(walk_deadband_on=args.walk_deadband_on))  # fmt: skip
        if args.depth_int8 is not None:
            from xbg.runtime.policy_int8 import with_depth_int8

            spec, errors = with_depth_int8(spec, args.depth_int8, frames=args.int8_frames)
            for name, error in errors.items():
                if error is not None:
                    print(f"int8 depth CNN of the {name.replace('_', ' ')}: largest difference {100 * error['max_rel']:.2f} % "
                          f"of the largest fp32 activation, RMS {100 * error['rms_rel']:.2f} % of the fp32 maps' RMS "
                          f"({args.int8_frames} frames of {args.depth_int8} not used to calibrate)")  # fmt: skip
        sha = spec.write(args.out)
    except (XbgError, ValueError) as exc:
        print(f"xbg policy: {exc}")
        return 2
    print(f"policy {args.out}: sha256 {sha}")
    return 0
