"""``xbg sim``: generate expert demonstrations in the simulator, relabel a policy's episodes,
label episodes with the simulator's privileged state, or render a scene to a video."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from xbg.cli.arguments import COUNT, IMAGE_SIZE, NONNEGATIVE, add_depth_model_argument, name_list
from xbg.spec.behaviours import BEHAVIOURS, SCENE_TYPES
from xbg.spec.timing import TIMING

if TYPE_CHECKING:
    from xbg.sim.expert import ExpertConfig

# xbg.sim.appearance.POOL_NAMES, spelled out so that building the parser imports no simulator.
APPEARANCE_POOLS = ("train", "heldout", "randomised")


def add_operator_argument(p: argparse.ArgumentParser) -> None:
    """``--operator KEY=VALUE`` (repeatable): the scripted operator's settings."""
    p.add_argument("--operator", action="append", type=operator_setting, default=[], metavar="KEY=VALUE",
                   help="a scripted-operator setting (an ExpertConfig field, VALUE as JSON), e.g. "
                        "catch_up_fraction=0 (no pauses in following) or 'catch_up_from_m=[1.7,2.0]'; repeatable")  # fmt: skip


def operator_setting(text: str) -> tuple[str, Any]:
    """One ``KEY=VALUE`` of ``--operator``, VALUE read as JSON and checked against the field's default type."""
    import json
    from dataclasses import fields

    from xbg.sim.expert import ExpertConfig

    key, sep, raw = text.partition("=")
    default_config = ExpertConfig()
    defaults = {f.name: getattr(default_config, f.name) for f in fields(default_config)}
    if not sep or key not in defaults:
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE with KEY one of {', '.join(defaults)}")
    try:
        value = _like(defaults[key], json.loads(raw))
    except json.JSONDecodeError:
        value = None  # not JSON: refused below, naming the type the field takes
    if type(value) is not type(defaults[key]):
        raise argparse.ArgumentTypeError(f"{key} takes a value like {json.dumps(defaults[key])}, got {raw!r}")
    try:
        ExpertConfig(**{key: value})
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc
    return key, value


def _like(default: Any, value: Any) -> Any:
    """A JSON value in the type of ``default``: ints as floats, same-length lists as tuples."""
    if isinstance(default, float) and type(value) is int:
        return float(value)
    if isinstance(default, tuple) and isinstance(value, list) and len(value) == len(default):
        return tuple(_like(d, v) for d, v in zip(default, value, strict=True))
    return value


def operator_config(settings: list[tuple[str, Any]]) -> ExpertConfig | None:
    """The operator of ``--operator`` settings; None (the defaults) when there are none."""
    from xbg.sim.expert import ExpertConfig

    return ExpertConfig(**dict(settings)) if settings else None


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sim", help="simulated HRI world: generate demonstrations, view scenes")
    cmds = p.add_subparsers(dest="sim_command", required=True, metavar="SIM_COMMAND")
    g = cmds.add_parser("generate", help="write expert demonstrations as a dataset (or robot-logger recordings)")
    g.add_argument("out", metavar="OUT_DATASET", help="dataset directory (created or extended)")
    g.add_argument("--behaviours", type=name_list(BEHAVIOURS), default="all", help="'all' or a comma list of behaviour names")
    g.add_argument("--episodes", type=COUNT, default=1, help="episodes per behaviour (sequence scenes with --scene sequence)")
    g.add_argument("--seed", type=NONNEGATIVE, default=0)
    g.add_argument("--workers", type=COUNT, default=1, help="worker processes")
    g.add_argument("--image-size", type=IMAGE_SIZE, default=TIMING.image_size,
                   help=f"head-camera image size in px ({TIMING.image_size}; 96 for the small demo)")
    g.add_argument("--appearance", choices=APPEARANCE_POOLS, default="train",
                   help="pool of humans and rooms (randomised: domain randomisation, for xbg backbone pretrain)")
    g.add_argument("--scene", choices=("single", "sequence"), default="single", help="one behaviour per episode, or a chain")
    g.add_argument("--format", choices=("zarr", "blf"), default="zarr", help="episode dataset, or robot-logger .mat + PNG")
    add_depth_model_argument(g)
    add_operator_argument(g)
    g.set_defaults(func=run_generate)
    v = cmds.add_parser("view", help="render head camera + third-person view of the expert in one scene")
    v.add_argument("out", metavar="OUT_VIDEO", help=".gif (pillow), .mp4 (needs PyAV), or .png: head-camera frames of every behaviour")
    v.add_argument("--behaviour", choices=SCENE_TYPES, default="handwave", help="a behaviour name or 'sequence'")
    v.add_argument("--seed", type=NONNEGATIVE, default=0)
    v.add_argument("--appearance", choices=APPEARANCE_POOLS, default="train")
    v.add_argument("--image-size", type=IMAGE_SIZE, default=TIMING.image_size, help="head-camera image size in px")
    v.add_argument("--every", type=COUNT, default=2, help="keep every n-th 30 Hz frame")
    v.set_defaults(func=run_view)
    r = cmds.add_parser("relabel", help="a policy drives fresh scenes; the scripted operator labels what it would do "
                                         "from each state (on-policy relabelling, DAgger)")  # fmt: skip
    r.add_argument("out", metavar="DATASET", help="dataset the relabelled episodes join (usually the policy's demonstrations)")
    r.add_argument("--policy", required=True, help="policy file (xbg policy / xbg train) or a directory holding policy.json")
    r.add_argument("--scenes", type=name_list(SCENE_TYPES), default="all",
                   help="'all' (every behaviour and 'sequence') or a comma list")
    r.add_argument("--episodes", type=COUNT, default=1, help="episodes per scene type")
    r.add_argument("--round", type=NONNEGATIVE, default=0, help="names the episodes and draws their scenes: a new round, new scenes")
    r.add_argument("--seed", type=NONNEGATIVE, default=0)
    r.add_argument("--every-frames", type=COUNT, default=TIMING.stride_frames,
                   help=f"a branch label every this many frames ({TIMING.stride_frames}: 10 Hz)")
    r.add_argument("--workers", type=COUNT, default=1, help="worker processes")
    add_depth_model_argument(r, of_network=True, unrecorded="the dataset's episodes'")
    add_operator_argument(r)
    r.set_defaults(func=run_relabel)
    lab = cmds.add_parser("label", help="privileged per-frame labels of simulated episodes (palms and face in the image, "
                                         "the person's distance, bearing and speed, box on the arms) from their stored state")  # fmt: skip
    lab.add_argument("dataset", metavar="DATASET", help="dataset of simulated episodes; those with current labels are skipped")
    lab.set_defaults(func=run_label)
    c = cmds.add_parser("check-expert", help="success rate of the scripted teleoperator per behaviour (no rendering)")
    c.add_argument("--behaviours", type=name_list(SCENE_TYPES), default="all",
                   help="'all' (every behaviour and 'sequence') or a comma list")
    c.add_argument("--seeds", type=COUNT, default=10, help="scenes per behaviour")
    c.add_argument("--first-seed", type=NONNEGATIVE, default=0)
    c.add_argument("--appearance", choices=APPEARANCE_POOLS, default="train")
    add_operator_argument(c)
    c.set_defaults(func=run_check_expert)


def run_generate(args: argparse.Namespace) -> int:
    import time

    from xbg.sim.generate import GenerateConfig, generate

    config = GenerateConfig(
        out=args.out, behaviours=args.behaviours, episodes=args.episodes, seed=args.seed, workers=args.workers, image_size=args.image_size,
        appearance=args.appearance, scene=args.scene, format=args.format, operator=operator_config(args.operator),
        depth_model=args.depth_model,
    )  # fmt: skip
    start = time.perf_counter()
    results = generate(config)
    elapsed = time.perf_counter() - start
    frames = sum(r["frames"] for r in results)
    ok = sum(bool(r["success"]) for r in results)
    print(f"wrote {len(results)} episodes, {frames} frames in {elapsed:.1f} s ({frames / max(elapsed, 1e-9):.1f} frames/s); "
          f"expert succeeded in {ok}/{len(results)}")  # fmt: skip
    for r in results:
        if not r["success"]:
            print(f"  expert failed: {r['episode_id']} ({r['reason']})")
    return 0


def run_label(args: argparse.Namespace) -> int:
    import time

    from xbg.sim.labels import label_dataset

    start = time.perf_counter()
    counts = label_dataset(args.dataset)
    print(f"labelled {counts['labelled']} episodes in {time.perf_counter() - start:.1f} s; {counts['current']} had current labels, "
          f"{counts['not_simulated']} are not simulated (no sim_qpos)")  # fmt: skip
    return 0


def run_relabel(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from xbg.evaluate.relabel import RelabelConfig, relabel, relabel_summary

    names = args.scenes
    config = RelabelConfig(policy=Path(args.policy), out=Path(args.out), scenes=names, episodes=args.episodes, seed=args.seed,
                           round=args.round, every_frames=args.every_frames, workers=args.workers,
                           operator=operator_config(args.operator), depth_model=args.depth_model)  # fmt: skip
    start = time.perf_counter()
    results = relabel(config)
    print(f"{relabel_summary(results)} ({time.perf_counter() - start:.1f} s)")
    return 0


def run_view(args: argparse.Namespace) -> int:
    from pathlib import Path

    from xbg.sim.scene import Scene
    from xbg.sim.view import render_episode, write_video

    if Path(args.out).suffix == ".png":
        from xbg.sim.view import behaviour_sheet

        print(f"wrote {behaviour_sheet(Path(args.out), seed=args.seed, image_size=args.image_size, appearance=args.appearance)}")
        return 0
    scene = Scene.sample(args.behaviour, args.seed, appearance=args.appearance)
    frames = render_episode(scene, image_size=args.image_size, every=args.every)
    path = write_video(frames, Path(args.out), fps=30.0 / args.every)
    print(f"wrote {path} ({len(frames)} frames, {scene.duration_s:.1f} s of {args.behaviour})")
    return 0


def run_check_expert(args: argparse.Namespace) -> int:
    import json

    from xbg.sim.expert_check import ExpertCheckConfig, check_expert

    names = args.behaviours
    report = check_expert(ExpertCheckConfig(behaviours=names, seeds=args.seeds, first_seed=args.first_seed,
                                            appearance=args.appearance, operator=operator_config(args.operator)))  # fmt: skip
    for name in names:
        r = report[name]
        far = r["farthest_follow_m"]
        walked = f"  person farthest {min(far):.2f}-{max(far):.2f} m while walking" if far else ""
        print(f"{name:18s} {r['success_rate'] * 100:5.1f} % of {r['trials']}  {r['reasons']}{walked}")
    print(json.dumps(report))
    return 0 if all(report[n]["success_rate"] >= 0.98 for n in names) else 1
