"""``xbg eval`` as a library call: policies, checkpoint selection, ablation, blending, report.

One ``ExperimentConfig`` describes the whole evaluation; ``run_experiment`` runs it against
the simulator and writes ``eval_report.json`` + ``eval_report.html`` into ``out_dir``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, Literal

from xbg.evaluate.policy import AlwaysWavePolicy, FrozenPolicy, Policy
from xbg.evaluate.rollout import SEEDS_PER_BEHAVIOUR, EvalConfig, Simulation, evaluate_policy
from xbg.evaluate.trial import TrialResult
from xbg.runtime.gate_config import GateConfig
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import RobotSpec, robot_spec
from xbg.spec.timing import DEFAULT_CHUNK_MIX, DEFAULT_SCHEDULE, TIMING

PolicyKind = Literal["checkpoint", "oracle", "frozen", "always_wave"]
SELECTION_SEED_OFFSET = SEEDS_PER_BEHAVIOUR // 2
"""Selection trials use seeds this far into each behaviour's block: disjoint from the
reported trials' seeds, so choosing an epoch does not inflate the reported rate."""


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig:
    """Everything ``xbg eval`` was asked to do.

    ``checkpoints`` are candidate checkpoint directories (or run directories whose
    sub-directories are checkpoints, e.g. one per epoch); with several, one is selected
    (``select_trials`` > 0: on that many separate trials per behaviour; 0: on the reported
    trials, as the paper did), or with ``ensemble`` all of them run as one policy, their
    outputs averaged (``xbg.runtime.ensemble``). ``ablation`` maps ``rgb``/``depth``/``rgbd``
    to checkpoints.
    ``blending`` > 0 chains that many random behaviours in one scene.
    """

    policy: PolicyKind = "checkpoint"
    checkpoints: tuple[Path, ...] = ()
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    select_trials: int = 0
    ensemble: bool = False
    walking_checkpoint: Path | None = None
    """A network whose walking values the policy sends instead of the checkpoints' (their
    joints are kept): the same network beside every candidate."""
    walk_start_agree: float | None = None
    """With a walking checkpoint: a standing robot starts a walk only when the checkpoint's own
    walking values ask for one too, some value at least this far from zero
    (``xbg.runtime.ensemble``); None: whenever the walking network asks."""
    ablation: tuple[tuple[str, Path], ...] = ()
    blending: int = 0
    out_dir: Path = Path("eval_out")
    robot: str = "icub_sim"
    device: str = "cpu"
    schedule: str = DEFAULT_SCHEDULE
    """When a checkpoint's outputs are sent (``RunnerConfig.schedule``): "due", "now" or "due-S"."""
    chunk_mix: str = DEFAULT_CHUNK_MIX
    """What a chunk network sends (``RunnerConfig.chunk_mix``): "mean", "shortest", "longest", "recent-S"
    or JOINTS/WALKING."""
    gate: GateConfig = field(default_factory=GateConfig)
    """The safety gate a checkpoint's outputs pass, as on the robot."""
    image_size: int | None = None
    """Rendered head-camera size; None = the first checkpoint's model input size (else 224)."""
    workers: int = 1
    """Processes running trials at once, each with its own simulator and policy
    (``xbg.evaluate.workers``); the results are those of one process."""
    worker_threads: int = 1
    """torch threads in each worker (when ``workers`` > 1)."""
    progress: bool = True

    def __post_init__(self) -> None:
        if self.walking_checkpoint is not None and (self.policy != "checkpoint" or self.ablation):
            raise ValueError("a walking checkpoint joins trained checkpoints: not with a reference policy or the ablation")
        if self.walk_start_agree is not None and self.walking_checkpoint is None:
            raise ValueError("walk_start_agree needs a walking checkpoint")
        if self.workers < 1 or self.worker_threads < 1:
            raise ValueError(f"workers and worker_threads must be >= 1, got {self.workers}, {self.worker_threads}")

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["checkpoints"] = [str(p) for p in self.checkpoints]
        out["ablation"] = {k: str(v) for k, v in self.ablation}
        out["walking_checkpoint"] = None if self.walking_checkpoint is None else str(self.walking_checkpoint)
        out["out_dir"] = str(self.out_dir)
        out["gate"]["protections"] = sorted(self.gate.protections)
        return out


def _epoch(path: Path) -> int | None:
    """``epoch_12`` -> 12; None for other names."""
    name = path.name
    return int(name[6:]) if name.startswith("epoch_") and name[6:].isdigit() else None


def expand_checkpoints(paths: tuple[Path, ...]) -> list[Path]:
    """Checkpoint directories, in order. A run directory expands to its epochs in order, then
    its ``average`` (the mean of the last epochs' weights) where training wrote one."""
    found: list[Path] = []
    for path in map(Path, paths):
        if (path / "checkpoint.json").is_file():
            found.append(path)
            continue
        children = [p.parent for p in path.glob("*/checkpoint.json")] if path.is_dir() else []
        epochs = sorted((c for c in children if _epoch(c) is not None), key=lambda c: _epoch(c) or 0)
        epochs += [c for c in children if c.name == "average"]
        # ``last/`` is the resumable copy of the newest state; it counts only without epochs.
        children = epochs or sorted(children)
        if not children:
            raise CheckpointError(f"{path}: neither a checkpoint directory (no checkpoint.json) nor a run directory containing any")
        found.extend(children)
    return found


def render_size(config: ExperimentConfig) -> int:
    """The head-camera size to render: as asked, else what the first checkpoint's model takes."""
    import json

    if config.image_size is not None:
        return config.image_size
    paths = list(config.checkpoints) + [p for _, p in config.ablation]
    if paths:
        info = json.loads((expand_checkpoints((paths[0],))[0] / "checkpoint.json").read_text())
        return int(info["model"]["image_size"])
    return TIMING.image_size


def make_policy(kind: PolicyKind, spec: RobotSpec, *, checkpoint: Path | Sequence[Path] | None = None,
                device: str = "cpu", schedule: str = DEFAULT_SCHEDULE, chunk_mix: str = DEFAULT_CHUNK_MIX,
                gate: GateConfig | None = None, walking_checkpoint: Path | None = None,
                walk_start_agree: float | None = None) -> Policy:
    """A reference policy, or a checkpoint's (several checkpoints: their ensemble; a walking
    checkpoint: its walking values sent, ``walk_start_agree`` as in ``ExperimentConfig``)."""
    if kind == "frozen":
        return FrozenPolicy(spec)
    if kind == "always_wave":
        return AlwaysWavePolicy(spec)
    if kind == "oracle":
        from xbg.evaluate.sim_adapter import OraclePolicy

        return OraclePolicy(spec)
    if checkpoint is None:
        raise CheckpointError("policy 'checkpoint' needs --checkpoint DIR")
    from xbg.evaluate.checkpoint_policy import CheckpointPolicy

    return CheckpointPolicy(checkpoint, spec, device=device, schedule=schedule, chunk_mix=chunk_mix, gate=gate,
                            walking_checkpoint=walking_checkpoint, walk_start_agree=walk_start_agree)


TrialsOf = Callable[[Callable[[], Policy], EvalConfig], list[TrialResult]]
"""Runs an evaluation's trials with the policy a factory makes (in-process or in workers)."""


def _evaluate_checkpoints(
    trials: TrialsOf, config: ExperimentConfig, spec: RobotSpec
) -> tuple[list[TrialResult], list[str], dict[str, Any] | None]:
    """Trials of the selected checkpoint, the candidates' names, the selection record."""
    from xbg.evaluate.checkpoint_policy import ensemble_name
    from xbg.evaluate.selection import select_checkpoint

    candidates = expand_checkpoints(config.checkpoints)
    ev = config.evaluation

    def run(path: Path | list[Path], evaluation: EvalConfig) -> list[TrialResult]:
        return trials(partial(make_policy, "checkpoint", spec, checkpoint=path, device=config.device,
                              schedule=config.schedule, chunk_mix=config.chunk_mix, gate=config.gate,
                              walking_checkpoint=config.walking_checkpoint, walk_start_agree=config.walk_start_agree),
                      evaluation)

    if config.ensemble:
        if len(candidates) < 2:
            raise CheckpointError(f"an ensemble needs two or more checkpoints; {config.checkpoints} "
                                  f"give {len(candidates)}")
        names = [str(p) for p in candidates]
        selection = {"rule": f"ensemble of the {len(names)} checkpoints given: outputs averaged before the gate",
                     "seeds": None, "candidates": [{"checkpoint": n} for n in names],
                     "selected": ensemble_name(candidates), "members": names}  # fmt: skip
        return run(candidates, ev), names, selection
    if len(candidates) == 1:
        only = str(candidates[0])
        selection = {"rule": "one checkpoint given: no selection", "seeds": None,
                     "candidates": [{"checkpoint": only}], "selected": only}  # fmt: skip
        return run(candidates[0], ev), [only], selection
    names = [str(p) for p in candidates]
    if config.select_trials > 0:
        sel_ev = replace(ev, trials=config.select_trials, seed_base=ev.seed_base + SELECTION_SEED_OFFSET, thumbnails=0)
        selection = select_checkpoint(
            {str(p): run(p, sel_ev) for p in candidates},
            seeds_note=f"{config.select_trials} selection trials per behaviour on seeds disjoint from the reported ones",
        )
        return run(Path(selection["selected"]), ev), names, selection
    per_candidate = {str(p): run(p, ev) for p in candidates}
    selection = select_checkpoint(
        per_candidate, seeds_note="selected on the reported trials themselves (optimistic, as in the paper)"
    )
    return per_candidate[selection["selected"]], names, selection


def run_experiment(config: ExperimentConfig, *, sim: Simulation | None = None) -> dict[str, Any]:
    """Run the evaluation and write the report; returns the report dict."""
    from xbg.evaluate.paper import ablation_table, format_table
    from xbg.evaluate.report import build_report, write_report

    spec = robot_spec(config.robot)
    if sim is not None and config.workers > 1:
        raise ValueError("workers > 1 build a simulator each: run_experiment takes no sim with them")
    make_sim: Callable[[], Simulation] | None = None
    if sim is None:
        from xbg.evaluate.sim_adapter import SimAdapter

        make_sim = partial(SimAdapter, spec, image_size=render_size(config))
        if config.workers == 1 or config.blending > 0:
            sim = make_sim()

    def trials_of(make: Callable[[], Policy], evaluation: EvalConfig) -> list[TrialResult]:
        if make_sim is not None and config.workers > 1:
            from xbg.evaluate.workers import evaluate_in_workers

            return evaluate_in_workers(make_sim, make, evaluation, workers=config.workers,
                                       threads=config.worker_threads, progress=config.progress)
        assert sim is not None
        return evaluate_policy(sim, make(), evaluation, progress=config.progress)

    ev = config.evaluation
    ablation = None
    selection = None
    if config.ablation:
        measured: dict[str, dict[str, Any]] = {}
        variant_trials: dict[str, list[TrialResult]] = {}
        for variant, path in config.ablation:
            trials = trials_of(partial(make_policy, "checkpoint", spec, checkpoint=path, device=config.device,
                                       schedule=config.schedule, chunk_mix=config.chunk_mix, gate=config.gate), ev)
            variant_trials[variant] = trials
            measured[variant] = build_report(trials, policy=variant)["behaviours"]
        ablation = ablation_table(measured, trials=ev.trials)
        print(format_table(ablation))
        main_variant = "rgbd" if "rgbd" in variant_trials else next(iter(variant_trials))
        trials, checkpoints = variant_trials[main_variant], [str(p) for _, p in config.ablation]
        label = f"ablation ({main_variant} shown)"
    elif config.policy == "checkpoint":
        trials, checkpoints, selection = _evaluate_checkpoints(trials_of, config, spec)
        selected = str(selection["selected"]) if selection else checkpoints[0]
        label = selected if selection and "members" in selection else Path(selected).name
        if label == "last" or label.startswith("epoch_"):
            label = f"{Path(selected).parent.name}/{label}"
        if config.walking_checkpoint is not None:
            walking = Path(config.walking_checkpoint)
            label += f" + walking {walking.parent.name}/{walking.name}"
            if config.walk_start_agree is not None:
                label += f" (starts agreed at {config.walk_start_agree:g})"
    else:
        trials, checkpoints = trials_of(partial(make_policy, config.policy, spec), ev), []
        label = trials[0].policy if trials else config.policy
    blending = None
    if config.blending > 0:
        from xbg.evaluate.blending import run_blending

        path: Path | list[Path] | None = Path(checkpoints[-1]) if checkpoints else None
        if selection:
            path = [Path(m) for m in selection["members"]] if "members" in selection else Path(selection["selected"])
        kind = config.policy if not config.ablation else "checkpoint"
        policy = make_policy(kind, spec, checkpoint=path, device=config.device, schedule=config.schedule,
                             chunk_mix=config.chunk_mix, gate=config.gate, walking_checkpoint=config.walking_checkpoint,
                             walk_start_agree=config.walk_start_agree)
        assert sim is not None
        blending = run_blending(sim, policy, n_interactions=config.blending, seed=ev.seed_base, appearance=ev.appearance)
    report = build_report(trials, policy=label, checkpoints=checkpoints, config=config.to_json(),
                          selection=selection, blending=blending, ablation=ablation)  # fmt: skip
    json_path, html_path = write_report(config.out_dir, report, trials)
    print(summary_text(report))
    print(f"report: {json_path}\n        {html_path}")
    return report


def summary_text(report: dict[str, Any]) -> str:
    """Console lines: rate and interval per behaviour, false triggers, blending, then one line
    per failed trial with the predicate's account of it."""
    lines = [f"policy {report['policy']}"]
    for name, b in report["behaviours"].items():
        lo, hi = b["wilson95"]
        fails = ", ".join(f"{k} {v}" for k, v in b["failures"].items())
        lines.append(f"  {name:18s} {b['successes']:3d}/{b['trials']:<3d} {100 * (b['rate'] or 0):5.1f} %  "
                     f"[{100 * lo:5.1f}, {100 * hi:5.1f}]  {fails}")  # fmt: skip
    ft = report["false_trigger_rate"]
    if ft["trials"]:
        lines.append(f"  false triggers     {ft['false_triggers']}/{ft['trials']}")
    if report["mean_rate"] is not None:
        lines.append(f"  mean interactive success {100 * report['mean_rate']:.1f} %")
    if report["blending"]:
        bl = report["blending"]
        lines.append(f"  blending {bl['completed']}/{bl['total']} completed ({100 * bl['fraction']:.0f} %)")
    if report.get("read_as"):
        lines.append("read as (the behaviour head's reading, trials):")
        lines += [f"  {scene:18s} " + ", ".join(f"{r} {n}" for r, n in row.items()) for scene, row in report["read_as"].items()]
    failed = [t for t in report["trials"] if not t["success"]]
    if failed:
        lines.append("failed trials:")
        lines += [f"  {t['behaviour']} seed {t['seed']}: {t['reason']}: {t['detail']}{_read_note(t)}" for t in failed]
    return "\n".join(lines)


def _read_note(trial: dict[str, Any]) -> str:
    belief = trial.get("belief")
    return "" if belief is None else f" (read as {belief['read_as']})"
