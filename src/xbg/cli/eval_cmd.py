"""``xbg eval``: closed-loop evaluation in the simulator, the paper's tables, the report."""

from __future__ import annotations

import argparse
from pathlib import Path

from xbg.cli.arguments import COUNT, NONNEGATIVE, POSITIVE, add_depth_model_argument, address, device
from xbg.evaluate.policy import BASELINES
from xbg.runtime.gate_config import WALK_DEADBAND_ON, GateConfig
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.robot import ROBOTS
from xbg.spec.timing import SCHEDULES


def add_runner_args(p: argparse.ArgumentParser) -> None:
    """How a checkpoint is run when no policy file says so: the schedule and the gate's walking
    dead-band (``RunnerConfig.schedule``, ``GateConfig.walk_deadband_on``)."""
    p.add_argument("--schedule", choices=SCHEDULES, default=None,
                   help="with --checkpoint: send each output when the time it predicts comes (due, the default) or "
                        "at once (now, the authors')")  # fmt: skip
    p.add_argument("--walk-deadband-on", choices=WALK_DEADBAND_ON, default=None,
                   help="with --checkpoint: the walking dead-band zeroes the command while all three values are "
                        "under it (command, the default) or each value under it (value, the paper)")  # fmt: skip


def schedule(args: argparse.Namespace) -> str:
    return args.schedule or "due"


def gate_config(args: argparse.Namespace) -> GateConfig:
    """The gate's settings the command line chose (the dead-band's scope; the rest defaults)."""
    return GateConfig() if args.walk_deadband_on is None else GateConfig(walk_deadband_on=args.walk_deadband_on)


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("eval", help="evaluate a policy closed loop in the simulator and write a report")
    what = p.add_argument_group("what is evaluated (one of)")
    what.add_argument("--policy", type=Path, default=None, metavar="FILE",
                      help="a policy file (policy.json, or a directory holding one): exactly what xbg run --policy "
                           "deploys, its schedule and gate included")  # fmt: skip
    what.add_argument("--checkpoint", action="append", type=Path, default=[],
                      help="checkpoint directory, or a run directory of per-epoch checkpoints; repeat to compare "
                           "several (the best is selected by closed-loop success, the rule stated in the report)")  # fmt: skip
    what.add_argument("--baseline", choices=BASELINES, default=None,
                      help="a reference policy that needs no training: the scripted operator (oracle), a robot that "
                           "holds still (frozen), one that waves at every cue (always_wave)")  # fmt: skip
    what.add_argument("--policy-server", metavar="HOST:PORT", type=address, default=None,
                      help="a policy served over the xbg-policy-1 protocol (xbg serve, examples/lerobot_policy_server.py): "
                           "every tick's observation goes to it, its answer goes through the safety gate")  # fmt: skip
    what.add_argument("--ablation", action="store_true",
                      help="evaluate --rgb, --depth and --rgbd checkpoints and print the paper's Table I beside them")  # fmt: skip
    for variant in ("rgb", "depth", "rgbd"):
        what.add_argument(f"--{variant}", type=Path, help=f"{variant} checkpoint for --ablation")
    p.add_argument("--server-timeout-s", type=POSITIVE, default=1 / 30,
                   help="with --policy-server: how long a tick waits for the answer before the gate HOLDs (default one "
                        "30 Hz period)")  # fmt: skip
    p.add_argument("--trials", type=COUNT, default=30, help="trials per behaviour (paper: 10 ablation, 30 RGB-D)")
    p.add_argument("--appearance", choices=("heldout", "train"), default="heldout",
                   help="pool the humans and rooms are drawn from (heldout: never seen in training)")  # fmt: skip
    add_depth_model_argument(p, of_network=True)
    p.add_argument("--behaviours", nargs="+", choices=BEHAVIOURS, default=list(BEHAVIOURS),
                   help="scenes to run; idle and passerby measure false triggers")  # fmt: skip
    p.add_argument("--select-trials", type=NONNEGATIVE, default=0,
                   help="with several checkpoints: choose on this many separate trials per behaviour "
                        "(0: choose on the reported trials, as the paper did)")  # fmt: skip
    p.add_argument("--blending", type=NONNEGATIVE, default=0, metavar="N",
                   help="also chain N random behaviours in one scene without resets (paper: 30)")  # fmt: skip
    p.add_argument("--offline", type=Path, metavar="DATASET",
                   help="no simulator: open-loop metrics of --checkpoint on DATASET's held-out episodes "
                        "(the checkpoint's validation split unless --episodes is given)")  # fmt: skip
    p.add_argument("--trace", type=Path, metavar="DATASET",
                   help="replay --episodes of a simulated DATASET closed loop with --policy or --checkpoint beside "
                        "their recordings: per-tick CSV and when the rollout first left the recording")  # fmt: skip
    p.add_argument("--episodes", nargs="+", default=None, help="episode ids for --offline or --trace")
    p.add_argument("--seed-base", type=NONNEGATIVE, default=None, help="first evaluation scene seed (default: far above training seeds)")
    p.add_argument("--robot", default="icub_sim", choices=ROBOTS, help="robot spec name")
    p.add_argument("--device", default="cpu", type=device, help="torch device for the network (cpu, cuda, cuda:N)")
    add_runner_args(p)
    p.add_argument("--threads", type=COUNT, default=None,
                   help="torch CPU threads, per worker with --workers (batch-1 ticks of a small net run best on 1 "
                        "on a busy CPU; default: torch's own, 1 per worker)")  # fmt: skip
    p.add_argument("--workers", type=COUNT, default=1,
                   help="processes running trials at once, each with its own simulator and network; the results "
                        "are one process's (e.g. 2 on a 2-core CPU with --threads 1)")  # fmt: skip
    p.add_argument("--no-frames", action="store_true", help="do not keep head-camera thumbnails for the report")
    p.add_argument("--operator-gap-every", type=NONNEGATIVE, default=0, metavar="FRAMES",
                   help="every FRAMES frames the scripted operator labels the next second from where the policy is; "
                        "each trial's measures then say how far the policy went from it (operator_gap_arms_rad, "
                        "operator_gap_walk_forward; 15: twice a second, about 20 %% more time; default 0: off)")  # fmt: skip
    p.add_argument("--record-failures", action="store_true",
                   help="run every failed trial again into a Rerun recording beside the report (trial_N.rrd), linked "
                        "from its page (needs rerun-sdk; xbg view --trial N does one trial)")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("eval_out"), help="report directory")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import importlib.util

    from xbg.evaluate.experiment import ExperimentConfig, run_experiment
    from xbg.evaluate.rollout import EVAL_SEED_BASE, EvalConfig

    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    if args.policy is not None and (args.schedule is not None or args.walk_deadband_on is not None):
        print("xbg eval --policy: the policy file holds its schedule and gate settings; no --schedule or "
              "--walk-deadband-on with it")
        return 2
    if args.offline is not None:
        return _offline(args)
    if args.trace is not None:
        return _trace(args)
    ablation = tuple((v, getattr(args, v)) for v in ("rgb", "depth", "rgbd") if getattr(args, v) is not None)
    if args.ablation and not ablation:
        print("xbg eval --ablation needs at least one of --rgb, --depth, --rgbd CHECKPOINT")
        return 2
    chosen = [flag for flag, given in (("--policy", args.policy is not None), ("--checkpoint", bool(args.checkpoint)),
                                       ("--baseline", args.baseline is not None), ("--ablation", args.ablation),
                                       ("--policy-server", args.policy_server is not None))
              if given]  # fmt: skip
    if len(chosen) != 1:
        print("xbg eval needs exactly one of --policy FILE, --checkpoint DIR, --baseline NAME, --policy-server HOST:PORT "
              "or --ablation"
              + (f" (got {' and '.join(chosen)})" if chosen else ""))
        return 2
    if args.record_failures and (args.ablation or args.policy_server is not None):
        print("xbg eval --record-failures runs a trial again from its report: not with --ablation or --policy-server")
        return 2
    if args.record_failures and importlib.util.find_spec("rerun") is None:
        print("xbg eval --record-failures needs rerun-sdk: pip install 'xbg[view]'")
        return 2
    evaluation = EvalConfig(
        behaviours=tuple(args.behaviours),
        trials=args.trials,
        appearance=args.appearance,
        seed_base=EVAL_SEED_BASE if args.seed_base is None else args.seed_base,
        thumbnails=0 if args.no_frames else 5,
        operator_gap_every=args.operator_gap_every,
    )
    config = ExperimentConfig(
        policy=args.policy,
        checkpoints=tuple(args.checkpoint),
        ablation=ablation if args.ablation else (),
        baseline=args.baseline,
        policy_server=args.policy_server,
        server_timeout_s=args.server_timeout_s,
        evaluation=evaluation,
        select_trials=args.select_trials,
        blending=args.blending,
        out_dir=args.out,
        robot=args.robot,
        device=args.device,
        schedule=schedule(args),
        gate=gate_config(args),
        workers=args.workers,
        worker_threads=args.threads or 1,
        depth_model=args.depth_model,
        record_failures=args.record_failures,
    )
    run_experiment(config)
    return 0


def _offline(args: argparse.Namespace) -> int:
    from xbg.dataset.atomic import write_json_atomic
    from xbg.evaluate.offline_predict import offline_metrics

    if len(args.checkpoint) != 1:
        print("xbg eval --offline needs exactly one --checkpoint DIR")
        return 2
    result = offline_metrics(args.checkpoint[0], args.offline, episode_ids=args.episodes, device=args.device)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "offline_report.json", result)
    for group, err in result["overall"]["groups"].items():
        print(f"  {group:11s} MAE {err['mae']:.4f}  RMSE {err['rmse']:.4f}")
    print(f"  onset delay median {result['overall']['onset_delay_s']['median']} s")
    print(f"report: {args.out / 'offline_report.json'}")
    return 0


def _trace(args: argparse.Namespace) -> int:
    import json

    from xbg.dataset.atomic import write_json_atomic
    from xbg.dataset.reader import Dataset
    from xbg.evaluate.experiment import network_policy
    from xbg.evaluate.sim_adapter import SimAdapter
    from xbg.evaluate.trace import replay, summarise, write_trace
    from xbg.runtime.policy_spec import PolicySpec, load_policy
    from xbg.spec.depth import episode_depth_model
    from xbg.spec.robot import robot_spec

    if (args.policy is None) == (len(args.checkpoint) != 1) or not args.episodes:
        print("xbg eval --trace DATASET needs --policy FILE or exactly one --checkpoint DIR, and --episodes ID [ID ...]")
        return 2
    spec = robot_spec(args.robot)
    dataset = Dataset(args.trace)
    policy_spec = (load_policy(args.policy).spec if args.policy is not None
                   else PolicySpec(checkpoint=args.checkpoint[0], schedule=schedule(args), gate=gate_config(args)))
    policy = network_policy(policy_spec, args.device, args.robot)
    first = dataset.episode(args.episodes[0])
    size = int(first["rgb"].shape[1])  # render as the recording was, with its depth
    sim = SimAdapter(spec, image_size=size, depth_model=episode_depth_model(first.meta) or "exact")
    args.out.mkdir(parents=True, exist_ok=True)
    summaries = []
    for episode_id in args.episodes:
        trace = replay(policy, sim, dataset.episode(episode_id), gate=policy_spec.gate)
        csv = write_trace(trace, spec, args.out)
        summaries.append(summarise(trace, spec))
        print(json.dumps(summaries[-1]))
        print(f"trace: {csv}")
    sim.close()
    write_json_atomic(args.out / "trace_summary.json", summaries)
    return 0
