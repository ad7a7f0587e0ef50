"""``make demo`` / ``xbg demo``: the whole system, end to end, on a 2-core CPU in <= 30 min.

Stages (each a library call, each with a progress bar):
1. generate a small demonstration set in the simulator (the scripted teleoperator, humans
   from the ``train`` appearance pool, images at the network's input size);
2. train the network of ``configs/small.yaml`` (the ``small`` preset, NOT the paper's network:
   96 px images, narrower layers) and, beside it, its walking network (``walking_network``),
   ``workers`` trainings at a time (with ``runs``: consecutive seeds; with ``ablation``: the
   RGB-only and depth-only variants too, as many of each);
3. evaluate the final checkpoints closed loop on fresh seeded scenes with humans from the
   ``heldout`` pool, idle/passer-by scenes included, in ``workers`` processes, and write the
   report.

With ``pretrain_backbone``, between 1 and 2 the YOLOv8n backbone is pretrained on the
simulator's privileged labels over randomised scenes and the demonstrations
(``pretrain_stage``), and every network trains on it, frozen, instead of on a random one.

With ``relabel_rounds``, between 2 and 3 each network's policy drives fresh training scenes
and the scripted operator labels what it would have done (``xbg.evaluate.relabel``); the
networks are trained again, from scratch, on the demonstrations and every round's
relabelled episodes of their own policies, once per round.

The networks' settings are those of the training config file alone (``DemoConfig.training``):
``xbg train --config configs/small.yaml`` trains the demo's network, and with
``--walk-weight 4`` its walking network (``WALKING_NETWORK``).

The paper-scale experiment needs a GPU; its command sequence is ``PAPER_COMMANDS`` below
(``xbg demo --paper`` prints it).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from xbg.spec.behaviours import BEHAVIOURS, INTERACTIVE
from xbg.spec.depth import DEFAULT_DEPTH_MODEL

if TYPE_CHECKING:
    from xbg.sim.expert import ExpertConfig
    from xbg.sim.generate import GenerateConfig
    from xbg.train.config import TrainConfig

PAPER_COMMANDS = """\
# Paper scale (GPU machine). 100 min of demonstrations = 180,000 frames at 30 Hz:
# ~14 min per behaviour over the 7 scene types is 61 episodes of ~14 s each.
xbg sim generate --behaviours all --episodes 61 --seed 0 --workers 16 data/sim_paper
# The full RGB-D network, 20 epochs, batch 64, Adam 3e-4 (one GPU; torchrun for several):
xbg train --config configs/paper.yaml --dataset data/sim_paper --out runs/paper_rgbd
# The ablation variants:
xbg train --config configs/paper.yaml --dataset data/sim_paper --out runs/paper_rgb --variant rgb
xbg train --config configs/paper.yaml --dataset data/sim_paper --out runs/paper_depth --variant depth
# Every epoch evaluated, selected on separate trials, reported on 30 fresh held-out trials:
xbg eval --checkpoint runs/paper_rgbd --select-trials 10 --trials 30 --appearance heldout --blending 30 --device cuda --out eval/paper_rgbd
# Table I side by side with the paper (10 trials, as the paper):
xbg eval --ablation --rgb runs/paper_rgb/epoch_19 --depth runs/paper_depth/epoch_19 --rgbd runs/paper_rgbd/epoch_19 --trials 10 --device cuda --out eval/ablation
"""


ONE_NETWORK = ("one network: no interval over networks can be claimed; networks of this recipe trained with "
               "other seeds differ by about 10 points (SD), so compare recipes with --runs 4 or more (xbg eval-runs --against)")
"""What a one-network demo says of the network-level interval it can claim (``demo_summary.json``)."""


def one_ensemble(n_networks: int) -> str:
    """What a demo of one ensemble of ``n_networks`` says of the interval it can claim."""
    return (f"one ensemble of {n_networks} networks: no interval over ensembles can be claimed; ensembles of this "
            "recipe trained with other seeds differ too, so compare recipes with --runs 4 or more (xbg eval-runs --against)")

SMALL_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "small.yaml"
"""The demo's training config (``DemoConfig.training``), in the repository's ``configs/``."""

PRETRAIN_SEED_OFFSET = 300
"""The randomised scenes of ``pretrain_stage`` are generated with seed ``DemoConfig.seed`` + this."""
PRETRAIN_EPOCHS, PRETRAIN_EVERY_FRAMES = 2, 4
"""``xbg backbone pretrain``'s settings in the demo (docs/training.md, "Domain randomisation")."""

WALKING_NETWORK: dict[str, Any] = {"walk_weight": 4.0}
"""What a walking network changes in the training config (``DemoConfig.walking_network``):
each walking value weighs 4 joints in the loss (``TrainConfig.walk_weight``)."""


@dataclass(frozen=True, kw_only=True)
class DemoConfig:
    """What the demo runs and how often, sized to fit 30 minutes on 2 CPU cores; what the
    networks are is the training config's (``training``).

    Args:
        training: the YAML training config of every network (``configs/small.yaml``).
        train_overrides: nested settings on top of it (``load_config``'s overrides), e.g.
            ``{"epochs": 2}`` (``xbg demo --epochs``) or a smaller network for tests.
        train_behaviours: behaviours demonstrated, ``episodes_per_behaviour`` episodes each.
        operator: the scripted operator's settings (None: ``ExpertConfig()``).
        eval_behaviours: behaviours evaluated, ``trials`` trials each.
        seed: the demonstrations' scene seeds and the first network's training seed.
        workers: processes at once: generating episodes, training networks (each on the
            torch threads divided among them, ``xbg.train.concurrent``) and running
            evaluation trials (``xbg.evaluate.workers``).
        eval_threads: torch threads per evaluating process (batch-1 ticks of the small net are
            fastest on one).
        runs: networks trained with consecutive seeds on the same demonstrations (``run``,
            ``run_1``, ...), evaluated one by one (``eval/run``, ``eval/run_1``, ...) and pooled
            as ``xbg eval-runs`` does (``eval/runs_summary.json``). A run's success moves more
            with its training than with any setting measured, so settings are compared across
            runs (docs/journal.md).
        ensemble: networks per policy: each of the ``runs`` policies sends the mean of this
            many networks' outputs (``EnsembleRunner``). Policy k's networks are runs k,
            k + runs, k + 2 runs, ... (seeds ``seed + k``, ``seed + k + runs``, ...), its
            walking network run k's; the first ``runs`` keep their names and seeds.
        ablation: also train the RGB-only and depth-only variants on the same data and seeds
            (``out/rgb/run``, ``out/depth/run_k``; ``runs`` networks of each) and evaluate every
            network on its own on the same trials: the paper's Table I in the simulator, over
            networks, with the paper's ordering tested from 2 runs on
            (``out/eval/ablation_summary.json``). Triples the training time.
        walking_network: also train, per network, a walking network on the same data and
            seed (``WALKING_NETWORK``) and evaluate each network's joints with its walking
            network's walking values (docs/journal.md, 2026-12-21, "a walking network of its own").
            It adds about a third to the training time. Not with ``ablation``.
        walk_start_agree: with the walking network, a standing robot starts a walk only when
            the network's own walking values ask for one too, some value at least this far
            from zero (None: whenever the walking network asks; docs/journal.md, 2026-12-22,
            "walks that both networks ask for").
        relabel_rounds: rounds of on-policy relabelling after the first training (0: none).
            Run k's policy labels its own episodes into ``out/relabelled/<run>``, a dataset
            that links the demonstrations and holds every round's relabelled episodes of that
            run; its networks then train again there (``xbg.evaluate.relabel``).
        relabel_episodes: relabelled episodes per scene type (each behaviour and a chained
            scene) per round and network.
        backbone_weights: a YOLOv8n backbone file (``xbg weights import``, ``xbg backbone
            pretrain``) every network trains on, frozen (None: the training config's).
        pretrain_backbone: pretrain one first (``pretrain_stage``) and train on it (the demo
            sets ``backbone_weights`` to its file); adds about 12 min on 2 cores.
        pretrain_episodes: randomised episodes per demonstrated behaviour for it.
        depth_model: the head camera's depth (``xbg.sim.depth_model.DEPTH_MODELS``) in every
            scene the demo renders: demonstrations, randomised and relabelled scenes, trials.
        max_steps: cap on each training's optimiser steps (tests).
        progress: progress bars.
    """

    training: Path = SMALL_CONFIG
    train_overrides: dict[str, Any] = field(default_factory=dict)
    train_behaviours: tuple[str, ...] = BEHAVIOURS
    episodes_per_behaviour: int = 16
    operator: ExpertConfig | None = None
    eval_behaviours: tuple[str, ...] = BEHAVIOURS
    trials: int = 3
    seed: int = 0
    workers: int = 2
    eval_threads: int = 1
    runs: int = 1
    ensemble: int = 1
    ablation: bool = False
    walking_network: bool = True
    walk_start_agree: float | None = 0.2
    relabel_rounds: int = 0
    relabel_episodes: int = 4
    backbone_weights: Path | None = None
    pretrain_backbone: bool = False
    pretrain_episodes: int = 24
    depth_model: str = DEFAULT_DEPTH_MODEL
    max_steps: int | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.runs < 1 or self.ensemble < 1:
            raise ValueError(f"runs and ensemble must be >= 1 (got {self.runs}, {self.ensemble})")
        if self.ensemble > 1 and self.ablation:
            raise ValueError("the ablation compares networks alone: no ensemble with it")
        if self.walking_network and self.ablation:
            raise ValueError("the ablation compares networks alone: set walking_network=False (--no-walking-network)")
        if self.relabel_rounds < 0 or self.relabel_episodes < 1 or (self.relabel_rounds and self.ablation):
            raise ValueError("relabel_rounds must be >= 0 and relabel_episodes >= 1; no relabelling with the ablation")
        if self.ablation and not set(self.eval_behaviours) & set(INTERACTIVE):
            raise ValueError(f"the ablation's Table I needs an interactive behaviour to evaluate, got {self.eval_behaviours}")
        if self.pretrain_episodes < 1:
            raise ValueError(f"pretrain_episodes must be >= 1 (got {self.pretrain_episodes})")
        from xbg.sim.depth_model import depth_sensor

        depth_sensor(self.depth_model)  # a known name, else ValueError


def _stage(name: str, times: dict[str, float], t0: float) -> None:
    times[name] = round(time.perf_counter() - t0, 1)
    print(f"[demo] {name} done in {times[name]:.0f} s", flush=True)


def train_config(dataset: Path, out: Path, config: DemoConfig, *, run: int = 0, walking: bool = False,
                 variant: str | None = None) -> TrainConfig:
    """A training of the demo: ``config.training`` with ``config.train_overrides``, on ``dataset``.
    Run k > 0 trains with seed ``config.seed + k`` into ``out/run_k``; its ``walking`` network
    (``WALKING_NETWORK``) with the same seed into ``out/run_k_walking``; ``variant`` replaces
    the model's input variant (the ablation); ``config.backbone_weights`` the backbone file."""
    from xbg.train.config import load_config

    name = ("run" if run == 0 else f"run_{run}") + ("_walking" if walking else "")
    demo = {"dataset": str(dataset), "out": str(out / name), "seed": config.seed + run, "max_steps": config.max_steps,
            "progress": config.progress, "tensorboard": False, "num_workers": 0}  # fmt: skip
    backbone = {"model": {"backbone": {"weights": str(config.backbone_weights)}}} if config.backbone_weights else {}
    return load_config(config.training, config.train_overrides, demo, WALKING_NETWORK if walking else {},
                       {"model": {"variant": variant}} if variant else {}, backbone)


def generate_config(out: Path, config: DemoConfig) -> GenerateConfig:
    """What ``generate_stage`` writes into ``out/dataset``: scenes of single behaviours, the
    demo's seed, ``train`` appearance pool, images at the network's input size."""
    from xbg.sim.generate import GenerateConfig

    return GenerateConfig(
        out=out / "dataset", behaviours=config.train_behaviours, episodes=config.episodes_per_behaviour,
        seed=config.seed, workers=config.workers, image_size=network_image_size(config), appearance="train",
        progress=config.progress, operator=config.operator, depth_model=config.depth_model,
    )  # fmt: skip


def network_image_size(config: DemoConfig) -> int:
    """The networks' input size, at which the demonstrations are rendered and evaluated [px]."""
    return train_config(Path(), Path(), config).model.image_size


def generate_stage(out: Path, config: DemoConfig) -> Path:
    from xbg.sim.generate import generate

    generate(generate_config(out, config))
    return out / "dataset"


def pretrain_stage(dataset: Path, out: Path, config: DemoConfig) -> Path:
    """``out/backbone.safetensors``: the YOLOv8n backbone pretrained on the privileged labels
    of ``config.pretrain_episodes`` randomised scenes per behaviour (``out/randomised``) and of
    the demonstrations in ``dataset``, both labelled here (``xbg sim label``)."""
    from xbg.sim.generate import GenerateConfig, generate
    from xbg.sim.labels import label_dataset
    from xbg.train.pretrain import PretrainConfig, pretrain

    randomised = out / "randomised"
    generate(GenerateConfig(out=randomised, behaviours=config.train_behaviours, episodes=config.pretrain_episodes,
                            seed=config.seed + PRETRAIN_SEED_OFFSET, workers=config.workers,
                            image_size=network_image_size(config), appearance="randomised", progress=config.progress,
                            operator=config.operator, depth_model=config.depth_model))  # fmt: skip
    for labelled in (randomised, dataset):
        label_dataset(labelled)
    weights = out / "backbone.safetensors"
    pretrain(PretrainConfig(train=(randomised, dataset), out=weights, epochs=PRETRAIN_EPOCHS,
                            every_frames=PRETRAIN_EVERY_FRAMES, seed=config.seed))  # fmt: skip
    return weights


def evaluated_checkpoints(run_dirs: list[Path]) -> tuple[Path, ...]:
    """Of each run, the newest epoch's checkpoint."""
    from xbg.evaluate.experiment import expand_checkpoints

    return tuple(expand_checkpoints((run_dir,))[-1] for run_dir in run_dirs)


def train_stage(datasets: list[Path], out: Path, config: DemoConfig) -> tuple[list[Path], list[Path]]:
    """The run directories of the ``config.runs`` x ``config.ensemble`` networks and of the
    ``config.runs`` walking networks (none without ``walking_network``), trained
    ``config.workers`` at a time; run k on ``datasets[k % config.runs]`` (its policy's data)."""
    from xbg.train.concurrent import train_concurrently

    n = config.runs * config.ensemble
    configs = [train_config(datasets[k % config.runs], out, config, run=k) for k in range(n)]
    if config.walking_network:
        configs += [train_config(datasets[k], out, config, run=k, walking=True) for k in range(config.runs)]
    # The demo owns its output directory: a second `make demo` trains its networks anew.
    runs = train_concurrently(configs, workers=config.workers, progress=config.progress, overwrite=True)
    return runs[:n], runs[n:]


def relabel_stage(dataset: Path, policies: list[Path], run_dirs: list[Path], out: Path, config: DemoConfig, *,
                  round_: int) -> list[Path]:
    """Round ``round_`` of relabelling: each run's policy labels ``config.relabel_episodes``
    fresh scenes of every demonstrated type (and chained scenes when every behaviour is
    demonstrated) into ``out/relabelled/<run>``, which links the demonstrations of
    ``dataset``; returns those datasets, in run order."""
    from xbg.dataset.writer import link_episodes
    from xbg.evaluate.relabel import RelabelConfig, relabel, relabel_summary

    chained = ("sequence",) if set(config.train_behaviours) == set(BEHAVIOURS) else ()
    datasets = []
    for k, (policy, run_dir) in enumerate(zip(policies, run_dirs, strict=True)):
        target = out / "relabelled" / run_dir.name
        link_episodes(dataset, target)
        results = relabel(RelabelConfig(policy=policy, out=target, scenes=(*config.train_behaviours, *chained), episodes=config.relabel_episodes,
                                        seed=config.seed + k, round=round_, workers=config.workers,
                                        operator=config.operator, depth_model=config.depth_model,
                                        progress=config.progress))  # fmt: skip
        print(f"[demo] {run_dir.name}, round {round_}: {relabel_summary(results)}", flush=True)
        datasets.append(target)
    return datasets


ABLATION_VARIANTS = ("rgb", "depth")
"""Trained beside the RGB-D network when ``DemoConfig.ablation`` is set."""


def ablation_stage(dataset: Path, out: Path, config: DemoConfig) -> dict[str, list[Path]]:
    """The RGB-only and depth-only networks, ``config.runs`` of each with the RGB-D networks'
    data, seeds and settings, trained ``config.workers`` at a time: variant -> run dirs."""
    from xbg.train.concurrent import train_concurrently

    configs = [train_config(dataset, out / v, config, run=k, variant=v) for v in ABLATION_VARIANTS for k in range(config.runs)]
    dirs = train_concurrently(configs, workers=config.workers, progress=config.progress, overwrite=True)
    return {v: dirs[i * config.runs : (i + 1) * config.runs] for i, v in enumerate(ABLATION_VARIANTS)}


def check_eval_seeds_unseen(dataset: Path, config: DemoConfig) -> None:
    """Refuse to evaluate on a scene seed that generated a training demonstration."""
    from xbg.dataset.reader import Dataset
    from xbg.evaluate.rollout import EVAL_SEED_BASE, check_disjoint, eval_seed

    training = [int(ep.meta["seed"]) for ep in Dataset(dataset).episodes if "seed" in ep.meta]
    evaluation = [eval_seed(b, i, base=EVAL_SEED_BASE) for b in config.eval_behaviours for i in range(config.trials)]
    check_disjoint(evaluation, training)


def write_policies(out: Path, run_dirs: list[Path], walking_dirs: list[Path], config: DemoConfig) -> list[Path]:
    """One policy file per run k < ``config.runs``: its newest epoch (with an ensemble, the
    mean of runs k, k + runs, ...), with its walking network's walking values and the
    walk-start agreement when there is one; ``out/policy.json`` for the first,
    ``out/policy_<run>.json`` for the others. What the demo evaluates is exactly these files,
    which ``xbg run --policy`` deploys."""
    from xbg.runtime.policy_spec import POLICY_FILE, PolicySpec

    n = config.runs
    walking: list[Path | None] = list(evaluated_checkpoints(walking_dirs)) if walking_dirs else [None] * n
    checkpoints = evaluated_checkpoints(run_dirs)
    paths = []
    for k, walk in enumerate(walking):
        members = checkpoints[k::n]
        spec = PolicySpec(checkpoint=members[0], ensemble_checkpoints=members[1:], walking_checkpoint=walk,
                          walk_start_agree=config.walk_start_agree if walk is not None else None)  # fmt: skip
        path = out / (POLICY_FILE if k == 0 else f"policy_{run_dirs[k].name}.json")
        spec.write(path)
        paths.append(path)
    return paths


def eval_stage(policy: Path, out: Path, config: DemoConfig) -> dict[str, Any]:
    """Closed-loop evaluation of the ``policy`` file into ``out/eval``."""
    # No selection: evaluating every epoch (the paper's selection) does not fit the demo's
    # budget. The report states what was evaluated.
    return _evaluate(out / "eval", config, policy=policy)


def runs_eval_stage(policies: list[Path], run_dirs: list[Path], eval_dir: Path, config: DemoConfig) -> dict[str, Any]:
    """Each network's policy evaluated on its own on the same trials (``eval_dir/<run>``), then
    the across-run summary (``xbg.evaluate.runs.summarise_runs``), written to
    ``eval_dir/runs_summary.json``."""
    from xbg.dataset.atomic import write_json_atomic
    from xbg.evaluate.runs import format_runs, load_runs, summarise_runs

    for policy, run_dir in zip(policies, run_dirs, strict=True):
        _evaluate(eval_dir / run_dir.name, config, policy=policy)
    summary = summarise_runs(load_runs([eval_dir / run_dir.name for run_dir in run_dirs]))
    write_json_atomic(eval_dir / "runs_summary.json", summary)
    print(format_runs(summary), flush=True)
    return summary


def ablation_eval_stage(ablation: dict[str, list[Path]], rgbd_reports: list[Path], out: Path, config: DemoConfig) -> dict[str, Any]:
    """Each variant's networks evaluated on their own on the RGB-D networks' trials
    (``out/eval/<variant>/<run>``, from policy files ``out/<variant>/policy*.json``), then
    Table I over networks with the paper's ordering tested (``xbg.evaluate.runs.ablation_runs``),
    written to ``out/eval/ablation_summary.json``."""
    from xbg.dataset.atomic import write_json_atomic
    from xbg.evaluate.runs import ablation_runs, format_ablation_runs, load_runs

    groups = {"rgbd": load_runs(rgbd_reports)}
    for variant, run_dirs in ablation.items():
        policies = write_policies(out / variant, run_dirs, [], config)
        runs_eval_stage(policies, run_dirs, out / "eval" / variant, config)
        groups[variant] = load_runs([out / "eval" / variant / run_dir.name for run_dir in run_dirs])
    result = ablation_runs(groups)
    write_json_atomic(out / "eval" / "ablation_summary.json", result)
    print(format_ablation_runs(result), flush=True)
    return result


def _evaluate(out_dir: Path, config: DemoConfig, *, policy: Path) -> dict[str, Any]:
    from xbg.evaluate.experiment import ExperimentConfig, run_experiment
    from xbg.evaluate.rollout import EvalConfig

    experiment = ExperimentConfig(
        policy=policy,
        evaluation=EvalConfig(behaviours=config.eval_behaviours, trials=config.trials, appearance="heldout"),
        out_dir=out_dir, workers=config.workers, worker_threads=config.eval_threads,
        depth_model=config.depth_model, progress=config.progress,
    )  # fmt: skip
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(config.eval_threads)
    try:
        return run_experiment(experiment)
    finally:
        torch.set_num_threads(before)


def _has_fast_bf16() -> bool:
    import torch

    from xbg.train.loop import autocast_dtype

    return autocast_dtype("auto", torch.device("cpu")) is not None


def run_demo(out_dir: str | Path, config: DemoConfig | None = None) -> int:
    """Generate -> train -> evaluate -> report, into ``out_dir``; returns the exit code 0."""
    import os

    # Headless rendering (the Makefile exports it too); must be set before mujoco loads.
    os.environ.setdefault("MUJOCO_GL", "egl")
    config = config or DemoConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    print(f"[demo] 1/3 generating {config.episodes_per_behaviour} episodes x {len(config.train_behaviours)} behaviours", flush=True)
    dataset = generate_stage(out, config)
    _stage("generate", times, t0)
    if config.pretrain_backbone:
        t0 = time.perf_counter()
        print(f"[demo] 1b/3 pretraining the backbone on {config.pretrain_episodes} randomised scenes per behaviour "
              "and the demonstrations", flush=True)  # fmt: skip
        config = replace(config, backbone_weights=pretrain_stage(dataset, out, config))
        _stage("pretrain", times, t0)
    t0 = time.perf_counter()
    several = config.runs > 1
    per_policy = "ensembles" if config.ensemble > 1 else "networks"  # what each of the runs' policies is
    networks = f"{config.runs} networks" if several else "the network"
    if config.ensemble > 1:
        networks = (f"{config.runs * config.ensemble} networks ({config.runs} ensemble{'s' * several} of "
                    f"{config.ensemble})")  # fmt: skip
    walking = (f" and {'their' if several else 'its'} walking network{'s' * several} (walking values weighing "
               f"{WALKING_NETWORK['walk_weight']:g} joints)") if config.walking_network else ""
    print(f"[demo] 2/3 training {networks} of {config.training.name} (not the paper's network){walking}", flush=True)
    if not _has_fast_bf16():
        print("[demo] this CPU has no AMX / AVX512-BF16, so training runs in fp32: the network and its walking "
              "network trained in 15.5 min on a 2-core AMD EPYC, one network alone in 33 min on a 2-core Xeon "
              "(7 min with AMX)", flush=True)  # fmt: skip
    run_dirs, walking_dirs = train_stage([dataset] * config.runs, out, config)
    _stage("train", times, t0)
    for round_ in range(1, config.relabel_rounds + 1):
        t0 = time.perf_counter()
        print(f"[demo] 2r/3 relabelling round {round_}: each policy drives {config.relabel_episodes} scenes per type, "
              "the operator labels them; then training again", flush=True)  # fmt: skip
        policies = write_policies(out, run_dirs, walking_dirs, config)
        datasets = relabel_stage(dataset, policies, run_dirs[: config.runs], out, config, round_=round_)
        _stage(f"relabel_{round_}", times, t0)
        t0 = time.perf_counter()
        run_dirs, walking_dirs = train_stage(datasets, out, config)
        _stage(f"train_{round_}", times, t0)
    ablation = None
    if config.ablation:
        t0 = time.perf_counter()
        print("[demo] 2b/3 training the RGB-only and depth-only variants (the ablation)", flush=True)
        ablation = ablation_stage(dataset, out, config)
        _stage("ablation", times, t0)
    t0 = time.perf_counter()
    each = f", each of the {config.runs} {per_policy} on its own" if several else ""
    each += f", then the {config.runs} RGB-only and depth-only ones" if ablation else ""
    print(f"[demo] 3/3 evaluating closed loop: {config.trials} held-out trials per scene type{each}", flush=True)
    policies = write_policies(out, run_dirs, walking_dirs, config)
    summary: dict[str, Any] = {"wall_time_s": times, "config": asdict(config), "policy": str(policies[0])}
    check_eval_seeds_unseen(out / "dataset", config)
    if config.runs > 1:
        policy_runs = run_dirs[: config.runs]  # each policy's first network names it
        across = runs_eval_stage(policies, policy_runs, out / "eval", config)
        rgbd_reports = [out / "eval" / run_dir.name for run_dir in policy_runs]
        where = out / "eval" / "runs_summary.json"
        a = across["across"]
        claim = (f"over {a['n_runs']} {per_policy}: mean {100 * a['mean']:.1f} %, 95 % t-interval "
                 f"{100 * a['t95'][0]:.1f}-{100 * a['t95'][1]:.1f} %") if a["t95"] else "no interval: no spread measured"  # fmt: skip
        summary.update(mean_rate=a["mean"], runs=across, report=str(where), network_level=claim)
    else:
        report = eval_stage(policies[0], out, config)
        rgbd_reports = [out / "eval" / "eval_report.json"]
        where = out / "eval" / "eval_report.html"
        summary.update(mean_rate=report["mean_rate"], false_trigger_rate=report["false_trigger_rate"]["rate"],
                       rates={b: v["rate"] for b, v in report["behaviours"].items()},
                       report=str(where),
                       network_level=one_ensemble(config.ensemble) if config.ensemble > 1 else ONE_NETWORK)  # fmt: skip
    if ablation:
        summary["ablation"] = ablation_eval_stage(ablation, rgbd_reports, out, config)
        where = out / "eval" / "ablation_summary.json"
        summary["report"] = str(where)
    _stage("eval", times, t0)
    times["total"] = round(time.perf_counter() - t_all, 1)
    from xbg.dataset.atomic import write_json_atomic

    write_json_atomic(out / "demo_summary.json", json.loads(json.dumps(summary, default=str)))
    print(f"[demo] {summary['network_level']}", flush=True)
    print(f"[demo] finished in {times['total'] / 60:.1f} min. Open {where}; run what was evaluated with "
          f"`xbg run --policy {policies[0]} --backend sim`", flush=True)
    return 0
