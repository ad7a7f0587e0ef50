"""``xbg demo``: the embedded default, end to end (simulate -> train ``small`` -> evaluate -> report)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from xbg.cli.arguments import COUNT, FRACTION, NONNEGATIVE, add_depth_model_argument
from xbg.cli.sim import add_operator_argument, operator_config

if TYPE_CHECKING:
    from xbg.demo import DemoConfig


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from xbg.demo import DemoConfig

    d = DemoConfig()
    p = sub.add_parser("demo", help="run the whole system on its embedded default (target: <= 30 min on 2 CPU cores)")
    p.add_argument("--out", default="demo_out", help="output directory")
    p.add_argument("--seed", type=NONNEGATIVE, default=None,
                   help="the demonstrations' scene seeds and the first network's training seed: another seed is "
                        f"another draw of the whole recipe, data included (default {d.seed})")
    p.add_argument("--episodes", type=COUNT, default=None, help=f"demonstrations per behaviour (default {d.episodes_per_behaviour})")
    p.add_argument("--epochs", type=COUNT, default=None, help="training epochs (default: the training config's)")
    p.add_argument("--runs", type=COUNT, default=None,
                   help="networks trained with consecutive seeds on the same demonstrations and evaluated one by one, "
                        "then pooled: mean, SD and 95 %% t-interval across runs (default 1)")
    p.add_argument("--ensemble", type=COUNT, default=None, metavar="N",
                   help="networks per policy, trained with other seeds, their outputs averaged (default 1)")
    p.add_argument("--max-steps", type=COUNT, default=None, help="cap on training steps (default: none)")
    p.add_argument("--ablation", action="store_true",
                   help="also train the RGB-only and depth-only variants (--runs of each) and evaluate every network on "
                        "its own: the paper's Table I over networks, its ordering tested from --runs 2 on")  # fmt: skip
    p.add_argument("--walking-network", action=argparse.BooleanOptionalAction, default=None,
                   help="train a walking network beside each network (walking values weighing 4 joints) and send "
                        "its walking values (default: on, except with --ablation, which takes networks alone)")
    p.add_argument("--trials", type=COUNT, default=None, help=f"evaluation trials per scene type (default {d.trials})")
    p.add_argument("--relabel-rounds", type=NONNEGATIVE, default=None,
                   help="rounds of on-policy relabelling after the first training: each network's policy drives fresh "
                        "scenes, the scripted operator labels them, the networks train again (default 0)")
    p.add_argument("--relabel-episodes", type=COUNT, default=None,
                   help=f"relabelled episodes per scene type, round and network (default {d.relabel_episodes})")
    backbone = p.add_mutually_exclusive_group()
    backbone.add_argument("--backbone-weights", type=Path, default=None, metavar="B.safetensors",
                          help="train every network on this frozen YOLOv8n backbone (xbg weights import, xbg backbone "
                               "pretrain) instead of a random one")  # fmt: skip
    backbone.add_argument("--pretrain-backbone", action="store_true",
                          help="first pretrain the backbone on randomised scenes and the demonstrations (about 12 min "
                               "more), then train every network on it")  # fmt: skip
    p.add_argument("--pretrain-episodes", type=COUNT, default=None,
                   help=f"randomised scenes per behaviour for --pretrain-backbone (default {d.pretrain_episodes})")
    add_operator_argument(p)
    add_depth_model_argument(p)
    p.add_argument("--walk-start-agree", type=FRACTION, default=None, metavar="F",
                   help="with the walking network: start a walk from standing only when the network's own walking "
                        f"values ask for one too (some value >= F; default {d.walk_start_agree}, 0: whenever the walking "
                        "network asks)")  # fmt: skip
    p.add_argument("--paper", action="store_true", help="print the paper-scale command sequence (GPU) and exit")
    p.set_defaults(func=run)


def demo_config(args: argparse.Namespace) -> DemoConfig:
    """The demo's config from its flags: a walking network unless asked for none, or for the
    ablation, which takes networks alone."""
    from dataclasses import replace

    from xbg.demo import DemoConfig

    walking = args.walking_network
    if walking is None:
        walking = not args.ablation
        if not walking:
            print("[demo] no walking network: --ablation takes networks alone")
    changes = {"seed": args.seed, "episodes_per_behaviour": args.episodes, "trials": args.trials, "runs": args.runs, "ensemble": args.ensemble,
               "max_steps": args.max_steps, "ablation": args.ablation or None, "walking_network": walking,
               "relabel_rounds": args.relabel_rounds, "relabel_episodes": args.relabel_episodes,
               "backbone_weights": args.backbone_weights, "pretrain_backbone": args.pretrain_backbone or None,
               "pretrain_episodes": args.pretrain_episodes, "operator": operator_config(args.operator),
               "depth_model": args.depth_model}
    config = replace(DemoConfig(), **{k: v for k, v in changes.items() if v is not None})
    if args.epochs is not None:
        config = replace(config, train_overrides={**config.train_overrides, "epochs": args.epochs})
    if args.walk_start_agree is not None:
        config = replace(config, walk_start_agree=args.walk_start_agree or None)  # 0: off
    return config


def run(args: argparse.Namespace) -> int:
    from xbg.demo import PAPER_COMMANDS, run_demo

    if args.paper:
        print(PAPER_COMMANDS, end="")
        return 0
    return run_demo(args.out, demo_config(args))
