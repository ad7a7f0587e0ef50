"""``make demo`` / ``xbg demo``: the whole system, end to end, on a 2-core CPU in <= 30 min.

Stages (each a library call, each with a progress bar):
1. generate a small demonstration set in the simulator (the scripted teleoperator, humans
   from the ``train`` appearance pool, small images);
2. train the ``small`` preset (NOT the paper's network: 96 px images, narrower layers) and,
   beside it, its walking network (``walking_network``), ``workers`` trainings at a time
   (with ``ensemble``/``runs``: consecutive seeds; with ``ablation``: once per input variant);
3. evaluate the final checkpoints (one policy when there are several) closed loop on fresh
   seeded scenes with humans from the ``heldout`` pool, idle/passer-by scenes included, in
   ``workers`` processes, and write the report.

The paper-scale experiment needs a GPU; its command sequence is ``PAPER_COMMANDS`` below
(``xbg demo --paper`` prints it).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from xbg.spec.behaviours import BEHAVIOURS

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


@dataclass(frozen=True, kw_only=True)
class DemoConfig:
    """Sizes of the embedded default, chosen to fit 30 minutes on 2 CPU cores.

    ``train_behaviours`` are generated ``episodes_per_behaviour`` times each; evaluation runs
    ``trials`` trials of each of ``eval_behaviours``. ``max_steps`` caps training (tests).
    """

    train_behaviours: tuple[str, ...] = BEHAVIOURS
    episodes_per_behaviour: int = 16
    sequence_episodes: int = 0
    """Chained scenes added to the demonstrations (4 behaviours one after another,
    ``Scene.sample("sequence")``, ~60 s each), so the networks see one interaction follow
    another. 8 of them (walk with payload then only last, no take-back) scored 52 against
    38 % on single scenes and 9/60 against 15/60 in blending, with more boxes dropped; 8 of
    the earlier draw (payload reception only last) 60 % and the same 15/60. One run each
    (docs/experiments.md): not the default on that evidence. 8 of the current draw (take-backs):
    52 % again, blending 1/30 on the first chain with 8 boxes dropped."""
    image_size: int = 96
    epochs: int = 5
    batch_size: int = 64
    group_windows: int = 8
    """Runs of 8 neighbouring windows per batch: 184 distinct frames encoded per 64 windows."""
    lr: float = 1e-3
    lr_schedule: str = "constant"
    """``TrainConfig.lr_schedule``: the cosine schedule scored worse closed loop
    (docs/experiments.md)."""
    keyframe_weight: float = 1.0
    """Windows its own state's extrapolation misses weigh more (``TrainConfig.keyframe_weight``)."""
    state_noise: float = 0.2
    """Gaussian noise on the z-scored proprioceptive input (``TrainConfig.state_noise``): over
    four trainings on data seeds 0, 0, 1 and 2 the same mean success as without it (60.0
    against 61.0 %) and fewer false triggers (4 against 12 of 80 scenes; docs/experiments.md)."""
    behaviour_weight: float = 0.1
    """Auxiliary loss naming each frame's behaviour from its image features
    (``TrainConfig.behaviour_weight``; adds ``behaviour_classes`` to the model when > 0)."""
    chunk_steps: int = 10
    """``ModelConfig.chunk_steps``: the network predicts the states 0.1, 0.2, ..., 1 s ahead and
    the runner sends the mean of the predictions due at each tick. With the gate's defaults
    (no walk-start rule, the dead-band on the command), against the one-output network with
    the former gate (the rule, a per-value dead-band) on the same four data/training seeds:
    73.0 against 60.0 % and, on fresh trials, 67.0 against 51.0 %, all 8 pairs better
    (docs/experiments.md, "The dead-band on the command")."""
    walk_branch: bool = False
    """``ModelConfig.walk_branch``: a second LSTM and head on the features detached, trained
    with the walking values weighing 4 joints (``TrainConfig.walk_branch_weight``), send the
    walking values; the first head, bit-identical to the network without it, the joints.
    Measured alone on four data/training seeds and two trial sets: 71.0 against 70.0 % (16
    trials decided differently, 10 for the branch; sign test p = 0.45), at 25 % more
    training time, so not the default (docs/experiments.md, "The walking branch alone")."""
    walking_network: bool = True
    """Also train, per network, a walking network on the same data and seed with the walking
    values weighing ``WALKING_NETWORK_WEIGHT`` joints in the loss (``run_walking``, ...), and
    evaluate each network's joints with its walking network's walking values
    (``xbg eval --walking-checkpoint``). On four data/training seeds and three trial sets,
    76.2 against 71.0 % (docs/experiments.md, "A walking network of its own"). Trained beside
    the network (``workers``), it adds about a third to the training time. Single networks
    only: set it False with ``ensemble``, ``takeover_episodes`` or ``ablation``."""
    walk_start_agree: float | None = 0.2
    """With the walking network: a standing robot starts a walk only when the network's own
    walking values ask for one too, some value at least this far from zero
    (``ExperimentConfig.walk_start_agree``; None: whenever the walking network asks). The
    walking network alone walked in idle scenes where the network did not (docs/experiments.md,
    "Walks that both networks ask for")."""
    average_last_epochs: int = 0
    """``TrainConfig.average_last_epochs``; when > 0 the demo evaluates ``RUN/average``.
    The mean of epochs 2-4 (3) scored no better than epoch 4 closed loop (docs/experiments.md)."""
    ensemble: int = 1
    """Networks trained (seeds ``seed``, ``seed + 1``, ...; ``run``, ``run_1``, ...) and evaluated
    as one policy, their outputs averaged before the gate (``xbg.runtime.ensemble``)."""
    runs: int = 1
    """Networks trained with consecutive seeds on the same demonstrations (``run``, ``run_1``,
    ...) and evaluated one by one (``eval/run``, ``eval/run_1``, ...), then pooled as ``xbg
    eval-runs`` does (``eval/runs_summary.json``: mean, SD and 95 % t-interval across runs).
    A run's success moves more with its training than with any setting measured (two
    trainings of the same data and seed that differed only in float rounding scored 40 and
    58 %), so settings are compared across runs. Each run adds a training and an evaluation."""
    max_steps: int | None = None
    takeover_episodes: int = 0
    """Per behaviour, after training: takeover rollouts of the trained network (the operator
    takes over at a random time; ``xbg.sim.generate``), then the networks are retrained from
    scratch on demonstrations + takeovers into ``out/takeover/`` and those are evaluated.
    0 = none: the round doubles the training time, past the 30-minute budget
    (docs/experiments.md)."""
    ablation: bool = False
    """Also train the RGB-only and depth-only variants on the same data and seed (into
    ``out/rgb``, ``out/depth``) and evaluate all three on the same trials: the paper's
    Table I in the simulator (``xbg eval --ablation``). Triples the training time."""
    model_overrides: dict[str, Any] = field(default_factory=dict)
    operator: ExpertConfig | None = None
    """The scripted operator's settings for the demonstrations (None: ``ExpertConfig()``)."""
    eval_behaviours: tuple[str, ...] = BEHAVIOURS
    trials: int = 3
    seed: int = 0
    workers: int = 2
    """Processes at once: generating episodes, training networks (each on the torch threads
    divided among them, ``xbg.train.concurrent``) and running evaluation trials
    (``xbg.evaluate.workers``)."""
    eval_threads: int = 1
    """torch threads per evaluating process: batch-1 ticks of the small net are fastest on one."""
    progress: bool = True

    def __post_init__(self) -> None:
        if self.ensemble < 1 or self.takeover_episodes < 0 or self.sequence_episodes < 0:
            raise ValueError(f"need ensemble >= 1 network, takeover_episodes and sequence_episodes >= 0, got "
                             f"{self.ensemble}, {self.takeover_episodes}, {self.sequence_episodes}")
        if self.ablation and (self.ensemble > 1 or self.takeover_episodes):
            raise ValueError("the ablation compares single networks: no ensemble or takeover round with it")
        if self.walking_network and (self.ensemble > 1 or self.takeover_episodes or self.ablation):
            raise ValueError("a walking network pairs with single networks: set walking_network=False "
                             "(--no-walking-network) for an ensemble, a takeover round or the ablation")
        if self.runs < 1 or (self.runs > 1 and (self.ensemble > 1 or self.takeover_episodes or self.ablation)):
            raise ValueError(f"runs must be >= 1, and several runs are single networks evaluated apart: no ensemble, "
                             f"takeover round or ablation with them (got runs={self.runs})")

    @property
    def networks(self) -> int:
        """How many networks the demo trains: the ensemble's members or the runs."""
        return max(self.ensemble, self.runs)


def _stage(name: str, times: dict[str, float], t0: float) -> None:
    times[name] = round(time.perf_counter() - t0, 1)
    print(f"[demo] {name} done in {times[name]:.0f} s", flush=True)


def generate_configs(out: Path, config: DemoConfig) -> list[GenerateConfig]:
    """What ``generate_stage`` writes into ``out/dataset``: the single-behaviour scenes, then
    the chained ones (if any), same seed, ``train`` appearance pool."""
    from xbg.sim.generate import GenerateConfig

    single = GenerateConfig(
        out=out / "dataset", behaviours=config.train_behaviours, episodes=config.episodes_per_behaviour,
        seed=config.seed, workers=config.workers, image_size=config.image_size, appearance="train",
        progress=config.progress, operator=config.operator,
    )  # fmt: skip
    chained = [replace(single, episodes=config.sequence_episodes, scene="sequence")] if config.sequence_episodes else []
    return [single, *chained]


def generate_stage(out: Path, config: DemoConfig) -> Path:
    from xbg.sim.generate import generate

    for stage in generate_configs(out, config):
        generate(stage)
    return out / "dataset"


WALKING_NETWORK_WEIGHT = 4.0
"""``TrainConfig.walk_weight`` of a walking network (``DemoConfig.walking_network``)."""


def train_config(dataset: Path, out: Path, config: DemoConfig, *, member: int = 0, walking: bool = False) -> TrainConfig:
    """The demo's training run: ``configs/small.yaml`` with the demo's sizes (tested to agree).
    Ensemble ``member`` k > 0 trains with seed ``config.seed + k`` into ``out/run_k``; its
    ``walking`` network with the same seed into ``out/run_k_walking``."""
    from xbg.model.config import model_preset
    from xbg.train.config import TrainConfig

    classes = {"behaviour_classes": len(BEHAVIOURS)} if config.behaviour_weight > 0 else {}
    model = model_preset("small", image_size=config.image_size,
                         **{"chunk_steps": config.chunk_steps, "walk_branch": config.walk_branch, **classes,
                            **config.model_overrides})
    name = ("run" if member == 0 else f"run_{member}") + ("_walking" if walking else "")
    return TrainConfig(
        dataset=str(dataset), out=str(out / name), model=model, epochs=config.epochs,
        batch_size=config.batch_size, group_windows=config.group_windows, lr=config.lr,
        lr_schedule=config.lr_schedule, keyframe_weight=config.keyframe_weight, state_noise=config.state_noise,
        behaviour_weight=config.behaviour_weight, average_last_epochs=config.average_last_epochs,
        max_steps=config.max_steps, seed=config.seed + member, walk_weight=WALKING_NETWORK_WEIGHT if walking else 1.0,
        progress=config.progress, tensorboard=False, num_workers=0,
    )  # fmt: skip


def evaluated_checkpoints(run_dirs: list[Path]) -> tuple[Path, ...]:
    """Of each run, the weight average where training wrote one, else the newest epoch."""
    from xbg.evaluate.experiment import expand_checkpoints

    return tuple(expand_checkpoints((run_dir,))[-1] for run_dir in run_dirs)


def takeover_stage(dataset: Path, run_dirs: list[Path], out: Path, config: DemoConfig) -> list[Path]:
    """Takeover rollouts of the trained networks (one ensemble policy) into ``dataset``, then
    the networks retrained on everything into ``out/takeover``; returns their run directories."""
    from functools import partial

    from xbg.evaluate.checkpoint_policy import load_checkpoint_policy
    from xbg.sim.generate import GenerateConfig, generate
    from xbg.spec.robot import ICUB_SIM

    checkpoints = [str(c) for c in evaluated_checkpoints(run_dirs)]
    generate(GenerateConfig(
        out=dataset, behaviours=config.train_behaviours, episodes=config.takeover_episodes, seed=config.seed,
        workers=config.workers, image_size=config.image_size, appearance="train", progress=config.progress,
        takeover_policy=partial(load_checkpoint_policy, checkpoints, ICUB_SIM), operator=config.operator,
    ))  # fmt: skip
    return train_stage(dataset, out / "takeover", config)[0]


def train_stage(dataset: Path, out: Path, config: DemoConfig) -> tuple[list[Path], list[Path]]:
    """The run directories of the ``config.networks`` networks and of their walking networks
    (none without ``walking_network``), trained ``config.workers`` at a time."""
    from xbg.train.concurrent import train_concurrently

    configs = [train_config(dataset, out, config, member=k) for k in range(config.networks)]
    if config.walking_network:
        configs += [train_config(dataset, out, config, member=k, walking=True) for k in range(config.networks)]
    runs = train_concurrently(configs, workers=config.workers, progress=config.progress)
    return runs[: config.networks], runs[config.networks :]


ABLATION_VARIANTS = ("rgb", "depth")
"""Trained beside the RGB-D network when ``DemoConfig.ablation`` is set."""


def ablation_stage(dataset: Path, out: Path, config: DemoConfig) -> dict[str, Path]:
    """The RGB-only and depth-only networks, same data, seed and settings, trained
    ``config.workers`` at a time: variant -> run dir."""
    from xbg.train.concurrent import train_concurrently

    configs = [train_config(dataset, out / variant, replace(config, model_overrides={**config.model_overrides,
                                                                                      "variant": variant}))
               for variant in ABLATION_VARIANTS]  # fmt: skip
    return dict(zip(ABLATION_VARIANTS, train_concurrently(configs, workers=config.workers, progress=config.progress),
                    strict=True))  # fmt: skip


def check_eval_seeds_unseen(dataset: Path, config: DemoConfig) -> None:
    """Refuse to evaluate on a scene seed that generated a training demonstration."""
    from xbg.dataset.reader import Dataset
    from xbg.evaluate.rollout import EVAL_SEED_BASE, check_disjoint, eval_seed

    training = [int(ep.meta["seed"]) for ep in Dataset(dataset).episodes if "seed" in ep.meta]
    evaluation = [eval_seed(b, i, base=EVAL_SEED_BASE) for b in config.eval_behaviours for i in range(config.trials)]
    check_disjoint(evaluation, training)


def eval_stage(run_dirs: list[Path], out: Path, config: DemoConfig, *, ablation: dict[str, Path] | None = None,
               walking_dirs: list[Path] | None = None) -> dict[str, Any]:
    """Closed-loop evaluation of the networks (one ensemble policy when several; with
    ``walking_dirs``, the walking values of its walking network) or, given the ``ablation``
    variants' run directories, of each variant and the RGB-D network on the same trials."""
    # No selection: evaluating every epoch (the paper's selection) does not fit the demo's
    # budget. Several runs are one ensemble policy. The report states what was evaluated.
    checkpoints = evaluated_checkpoints(run_dirs)
    check_eval_seeds_unseen(out / "dataset", config)
    variants: tuple[tuple[str, Path], ...] = ()
    if ablation:
        variants = (*zip(ablation, evaluated_checkpoints(list(ablation.values())), strict=True), ("rgbd", checkpoints[0]))
    walking = evaluated_checkpoints(walking_dirs)[0] if walking_dirs else None
    return _evaluate(checkpoints, out / "eval", config, variants=variants, walking=walking)


def runs_eval_stage(run_dirs: list[Path], out: Path, config: DemoConfig, *,
                    walking_dirs: list[Path] | None = None) -> dict[str, Any]:
    """Each network evaluated on its own (with its walking network, if any) on the same trials
    (``out/eval/<run>``), then the across-run summary (``xbg.evaluate.runs.summarise_runs``),
    written to ``out/eval/runs_summary.json``."""
    from xbg.dataset.atomic import write_json_atomic
    from xbg.evaluate.runs import format_runs, load_runs, summarise_runs

    check_eval_seeds_unseen(out / "dataset", config)
    walking: list[Path | None] = list(evaluated_checkpoints(walking_dirs)) if walking_dirs else [None] * len(run_dirs)
    for run_dir, checkpoint, walk in zip(run_dirs, evaluated_checkpoints(run_dirs), walking, strict=True):
        _evaluate((checkpoint,), out / "eval" / run_dir.name, config, walking=walk)
    summary = summarise_runs(load_runs([out / "eval" / run_dir.name for run_dir in run_dirs]))
    write_json_atomic(out / "eval" / "runs_summary.json", summary)
    print(format_runs(summary), flush=True)
    return summary


def _evaluate(checkpoints: tuple[Path, ...], out_dir: Path, config: DemoConfig, *,
              variants: tuple[tuple[str, Path], ...] = (), walking: Path | None = None) -> dict[str, Any]:
    from xbg.evaluate.experiment import ExperimentConfig, run_experiment
    from xbg.evaluate.rollout import EvalConfig

    experiment = ExperimentConfig(
        policy="checkpoint", checkpoints=checkpoints, ensemble=len(checkpoints) > 1, ablation=variants,
        walking_checkpoint=walking, walk_start_agree=config.walk_start_agree if walking is not None else None,
        evaluation=EvalConfig(behaviours=config.eval_behaviours, trials=config.trials, appearance="heldout"),
        out_dir=out_dir, image_size=config.image_size, workers=config.workers, worker_threads=config.eval_threads,
        progress=config.progress,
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
    chains = f" + {config.sequence_episodes} chained scenes" if config.sequence_episodes else ""
    print(f"[demo] 1/3 generating {config.episodes_per_behaviour} episodes x {len(config.train_behaviours)} behaviours{chains}", flush=True)
    dataset = generate_stage(out, config)
    _stage("generate", times, t0)
    t0 = time.perf_counter()
    networks = f"{config.networks} networks of " if config.networks > 1 else ""
    walking = (f" and {'their' if config.networks > 1 else 'its'} walking network{'s' * (config.networks > 1)} "
               f"(walking values weighing {WALKING_NETWORK_WEIGHT:g} joints)") if config.walking_network else ""
    print(f"[demo] 2/3 training {networks}the 'small' preset (not the paper's network){walking}", flush=True)
    if not _has_fast_bf16():
        print("[demo] this CPU has no AMX / AVX512-BF16, so training runs in fp32: the network and its walking "
              "network trained in 15.5 min on a 2-core AMD EPYC, one network alone in 33 min on a 2-core Xeon "
              "(7 min with AMX)", flush=True)  # fmt: skip
    run_dirs, walking_dirs = train_stage(dataset, out, config)
    _stage("train", times, t0)
    ablation = None
    if config.ablation:
        t0 = time.perf_counter()
        print("[demo] 2b/3 training the RGB-only and depth-only variants (the ablation)", flush=True)
        ablation = ablation_stage(dataset, out, config)
        _stage("ablation", times, t0)
    if config.takeover_episodes:
        t0 = time.perf_counter()
        print(f"[demo] 2b/3 {config.takeover_episodes} takeover rollouts per behaviour, then retraining on them too", flush=True)
        run_dirs = takeover_stage(dataset, run_dirs, out, config)
        _stage("takeover", times, t0)
    t0 = time.perf_counter()
    each = f", each of the {config.runs} networks on its own" if config.runs > 1 else ""
    print(f"[demo] 3/3 evaluating closed loop: {config.trials} held-out trials per scene type{each}", flush=True)
    summary: dict[str, Any] = {
        "wall_time_s": times,
        "config": {**asdict(replace(config, model_overrides={})), "model_overrides": config.model_overrides},
    }
    if config.runs > 1:
        across = runs_eval_stage(run_dirs, out, config, walking_dirs=walking_dirs)
        where = out / "eval" / "runs_summary.json"
        summary.update(mean_rate=across["across"]["mean"], runs=across, report=str(where))
    else:
        report = eval_stage(run_dirs, out, config, ablation=ablation, walking_dirs=walking_dirs)
        where = out / "eval" / "eval_report.html"
        summary.update(mean_rate=report["mean_rate"], false_trigger_rate=report["false_trigger_rate"]["rate"],
                       rates={b: v["rate"] for b, v in report["behaviours"].items()}, ablation=report.get("ablation"),
                       report=str(where))  # fmt: skip
    _stage("eval", times, t0)
    times["total"] = round(time.perf_counter() - t_all, 1)
    from xbg.dataset.atomic import write_json_atomic

    write_json_atomic(out / "demo_summary.json", json.loads(json.dumps(summary, default=str)))
    print(f"[demo] finished in {times['total'] / 60:.1f} min. Open {where}", flush=True)
    return 0
