"""``xbg eval`` as a library call: policies, checkpoint selection, ablation, blending, report.

One ``ExperimentConfig`` describes the whole evaluation; ``run_experiment`` runs it against
the simulator and writes ``eval_report.json`` + ``eval_report.html`` into ``out_dir``. What is
evaluated is a policy file (``xbg.runtime.policy_spec``: exactly what ``xbg run --policy``
deploys), candidate checkpoints (each as a policy with the config's schedule and gate, one
selected), the ablation's checkpoints, or a reference policy (``baseline``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, Literal

from xbg.evaluate.policy import BASELINES, AlwaysWavePolicy, FrozenPolicy
from xbg.evaluate.rollout import SEEDS_PER_BEHAVIOUR, EvalConfig, PolicyFactory, Simulation, evaluate_policy
from xbg.evaluate.trial import TrialResult
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.policy_spec import PolicySpec, build_runner, load_policy, trained_depth_model
from xbg.spec.control import Policy
from xbg.spec.errors import CheckpointError, XbgError
from xbg.spec.robot import robot_spec
from xbg.spec.timing import TIMING

BaselineKind = Literal["oracle", "frozen", "always_wave"]
SELECTION_SEED_OFFSET = SEEDS_PER_BEHAVIOUR // 2
"""Selection trials use seeds this far into each behaviour's block: disjoint from the
reported trials' seeds, so choosing an epoch does not inflate the reported rate."""


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig:
    """Everything ``xbg eval`` was asked to do; exactly one of ``policy``, ``checkpoints``,
    ``ablation``, ``baseline`` and ``policy_server`` says what is evaluated.

    ``policy`` is a policy file (its own schedule and gate). ``checkpoints`` are candidate
    checkpoint directories (or run directories whose sub-directories are checkpoints, one per
    epoch), each run with ``schedule`` and ``gate``; with several, one is selected
    (``select_trials`` > 0: on that many separate trials per behaviour; 0: on the reported
    trials, as the paper did). ``ablation`` maps ``rgb``/``depth``/``rgbd`` to checkpoints.
    ``blending`` > 0 chains that many random behaviours in one scene.
    """

    policy: Path | None = None
    checkpoints: tuple[Path, ...] = ()
    ablation: tuple[tuple[str, Path], ...] = ()
    baseline: BaselineKind | None = None
    policy_server: str | None = None
    """"HOST:PORT" of a policy served over ``xbg-policy-1`` (``xbg.remote``), run behind ``gate``."""
    server_timeout_s: float = 1 / 30
    """How long a tick waits for the server's answer before the gate HOLDs."""
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    select_trials: int = 0
    blending: int = 0
    out_dir: Path = Path("eval_out")
    robot: str = "icub_sim"
    device: str = "cpu"
    schedule: str = "due"
    """When a candidate checkpoint's outputs are sent (``RunnerConfig.schedule``): "due" or "now"."""
    gate: GateConfig = field(default_factory=GateConfig)
    """The safety gate of candidate checkpoints and reference policies, as on the robot."""
    workers: int = 1
    """Processes running trials at once, each with its own simulator and policy
    (``xbg.evaluate.workers``); the results are those of one process."""
    worker_threads: int = 1
    """torch threads in each worker (when ``workers`` > 1)."""
    depth_model: str | None = None
    """The head camera's depth (``xbg.sim.depth_model``); None: the one the candidate network's
    demonstrations had (``trained_depth_model``), exact when it records none."""
    record_failures: bool = False
    """Run every failed trial again into a Rerun recording beside the report, linked from its
    page (``xbg.evaluate.rerun_view``; not with the ablation or a policy server)."""
    progress: bool = True

    def __post_init__(self) -> None:
        from xbg.sim.depth_model import depth_sensor

        if self.depth_model is not None:
            depth_sensor(self.depth_model)  # a known name, else ValueError
        chosen = [name for name, given in (("policy", self.policy is not None), ("checkpoints", self.checkpoints),
                                           ("ablation", self.ablation), ("baseline", self.baseline is not None),
                                           ("policy_server", self.policy_server is not None))
                  if given]  # fmt: skip
        if len(chosen) != 1:
            raise ValueError(f"evaluate exactly one of a policy file, checkpoints, the ablation, a baseline or a policy server; got "
                             f"{chosen or 'none'}")
        if self.baseline is not None and self.baseline not in BASELINES:
            raise ValueError(f"baseline must be one of {', '.join(BASELINES)}, got {self.baseline!r}")
        if self.record_failures and (self.ablation or self.policy_server is not None):
            raise ValueError("record_failures runs a trial again from its report: not with the ablation or a policy server")
        if self.workers < 1 or self.worker_threads < 1:
            raise ValueError(f"workers and worker_threads must be >= 1, got {self.workers}, {self.worker_threads}")

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["policy"] = None if self.policy is None else str(self.policy)
        out["checkpoints"] = [str(p) for p in self.checkpoints]
        out["ablation"] = {k: str(v) for k, v in self.ablation}
        out["out_dir"] = str(self.out_dir)
        out["gate"] = self.gate.to_json()
        return out


def _epoch(path: Path) -> int | None:
    """``epoch_12`` -> 12; None for other names."""
    name = path.name
    return int(name[6:]) if name.startswith("epoch_") and name[6:].isdigit() else None


def expand_checkpoints(paths: tuple[Path, ...]) -> list[Path]:
    """Checkpoint directories, in order. A run directory expands to its epochs in order."""
    found: list[Path] = []
    for path in map(Path, paths):
        if (path / "checkpoint.json").is_file():
            found.append(path)
            continue
        children = [p.parent for p in path.glob("*/checkpoint.json")] if path.is_dir() else []
        epochs = sorted((c for c in children if _epoch(c) is not None), key=lambda c: _epoch(c) or 0)
        # ``last/`` is the resumable copy of the newest state; it counts only without epochs.
        children = epochs or sorted(children)
        if not children:
            raise CheckpointError(f"{path}: neither a checkpoint directory (no checkpoint.json) nor a run directory containing any")
        found.extend(children)
    return found


def image_size_of(checkpoint: Path) -> int:
    """The input image size of a checkpoint's network [px]."""
    import json

    return int(json.loads((Path(checkpoint) / "checkpoint.json").read_text())["model"]["image_size"])


def network_policy(spec: PolicySpec, device: str, robot: str, sim: Simulation | None = None) -> Policy:
    """The runner of a policy spec, as a loop ``Policy`` (``sim`` is ignored: a network sees
    only its observations). Module level so that worker processes can unpickle it."""
    runner = build_runner(spec, device=device, robot=robot_spec(robot))
    runner.name = spec.label  # names each trial in the report
    return runner


def baseline_policy(kind: str, robot: str, sim: Simulation) -> Policy:
    """A reference policy that needs no training (the oracle and the always-wave policy read
    the scene from ``sim``)."""
    spec = robot_spec(robot)
    if kind == "frozen":
        return FrozenPolicy(spec)
    if kind == "always_wave":
        return AlwaysWavePolicy(spec, sim)
    if kind == "oracle":
        from xbg.evaluate.sim_adapter import OraclePolicy

        return OraclePolicy(spec, sim)  # type: ignore[arg-type]
    raise ValueError(f"unknown baseline {kind!r}; known: {', '.join(BASELINES)}")


def check_loadable(specs: list[PolicySpec], *, robot: str) -> None:
    """Build every policy's runner once before any trial runs, so that a corrupt or foreign
    checkpoint (or a walking network that does not fit its network) among several is refused
    up front, not after the trials of the ones before it."""
    for spec in specs:
        build_runner(spec, robot=robot_spec(robot))


TrialsOf = Callable[[PolicyFactory, GateConfig, EvalConfig], list[TrialResult]]
"""Runs an evaluation's trials with the policy a factory makes (in-process or in workers)."""


def _evaluate_candidates(
    trials: TrialsOf, config: ExperimentConfig, candidates: list[PolicySpec]
) -> tuple[list[TrialResult], PolicySpec, dict[str, Any]]:
    """Trials of the selected candidate, the candidate, the selection record."""
    from xbg.evaluate.selection import select_checkpoint

    ev = config.evaluation

    def run(spec: PolicySpec, evaluation: EvalConfig) -> list[TrialResult]:
        return trials(partial(network_policy, spec, config.device, config.robot), spec.gate, evaluation)

    if len(candidates) == 1:
        only = str(candidates[0].checkpoint)
        selection = {"rule": "one policy given: no selection", "seeds": None,
                     "candidates": [{"checkpoint": only}], "selected": only}  # fmt: skip
        return run(candidates[0], ev), candidates[0], selection
    by_name = {str(c.checkpoint): c for c in candidates}
    if config.select_trials > 0:
        sel_ev = replace(ev, trials=config.select_trials, seed_base=ev.seed_base + SELECTION_SEED_OFFSET, thumbnails=0)
        selection = select_checkpoint(
            {name: run(c, sel_ev) for name, c in by_name.items()},
            seeds_note=f"{config.select_trials} selection trials per behaviour on seeds disjoint from the reported ones",
        )
        chosen = by_name[selection["selected"]]
        return run(chosen, ev), chosen, selection
    per_candidate = {name: run(c, ev) for name, c in by_name.items()}
    selection = select_checkpoint(
        per_candidate, seeds_note="selected on the reported trials themselves (optimistic, as in the paper)"
    )
    return per_candidate[selection["selected"]], by_name[selection["selected"]], selection


def remote_policy(address: str, robot: str, timeout_s: float, sim: Simulation | None = None) -> Policy:
    """A policy served at ``address`` (``sim`` is ignored: it sees only its observations).
    Module level so that worker processes can unpickle it; each worker dials its own connection."""
    from xbg.remote.client import RemotePolicy

    return RemotePolicy(address, robot_spec(robot), timeout_s=timeout_s)


def _server_hello(address: str, robot: str) -> dict[str, Any]:
    """The server's hello, before any trial: a server that is not there is refused at once."""
    from xbg.remote.client import RemotePolicy, ServerUnavailable

    probe = RemotePolicy(address, robot_spec(robot))
    try:
        return probe.connect()
    except ServerUnavailable as exc:
        raise XbgError(str(exc)) from None
    finally:
        probe.close()


def run_experiment(config: ExperimentConfig, *, sim: Simulation | None = None) -> dict[str, Any]:
    """Run the evaluation and write the report; returns the report dict."""
    from xbg.evaluate.paper import ablation_table, format_table
    from xbg.evaluate.report import build_report, write_report

    if sim is not None and config.workers > 1:
        raise ValueError("workers > 1 build a simulator each: run_experiment takes no sim with them")
    loaded = None if config.policy is None else load_policy(config.policy)
    candidates = [PolicySpec(checkpoint=p, schedule=config.schedule, gate=config.gate)
                  for p in expand_checkpoints(config.checkpoints)] if config.checkpoints else []  # fmt: skip
    if loaded is not None:
        candidates = [loaded.spec]
    ablation_specs = {v: PolicySpec(checkpoint=Path(p), schedule=config.schedule, gate=config.gate)
                      for v, p in config.ablation}  # fmt: skip
    check_loadable([*candidates, *ablation_specs.values()], robot=config.robot)
    # The head camera renders at the network's input size (the checkpoint is its only source);
    # reference policies do not look, and render at the paper's size.
    first = candidates[0].checkpoint if candidates else (config.ablation[0][1] if config.ablation else None)
    if first is not None:
        first = expand_checkpoints((first,))[0]
    size = TIMING.image_size if first is None else image_size_of(first)
    server = None if config.policy_server is None else _server_hello(config.policy_server, config.robot)
    if server is not None:  # a served policy says what it looks at
        size = int(server.get("image_size") or TIMING.image_size)
    if config.depth_model is None:  # the depth the network was trained on, as its image size
        recorded = None if first is None else trained_depth_model(first)
        config = replace(config, depth_model=recorded or "exact")
        if first is not None:
            print(f"[eval] depth model: {config.depth_model}"
                  + (" (as the network's demonstrations)" if recorded else " (the network records none)"), flush=True)
    make_sim: Callable[[], Simulation] | None = None
    if sim is None:
        from xbg.evaluate.sim_adapter import SimAdapter

        make_sim = partial(SimAdapter, robot_spec(config.robot), image_size=size, depth_model=config.depth_model)
        if config.workers == 1 or config.blending > 0:
            sim = make_sim()

    def trials_of(make: PolicyFactory, gate: GateConfig, evaluation: EvalConfig) -> list[TrialResult]:
        if make_sim is not None and config.workers > 1:
            from xbg.evaluate.workers import evaluate_in_workers

            return evaluate_in_workers(make_sim, make, evaluation, gate=gate, workers=config.workers,
                                       threads=config.worker_threads, progress=config.progress)
        assert sim is not None
        return evaluate_policy(sim, make(sim), evaluation, gate=gate, progress=config.progress)

    ev = config.evaluation
    ablation = None
    selection = None
    chosen: PolicySpec | None = None
    checkpoints: list[str] = []
    if config.ablation:
        measured: dict[str, dict[str, Any]] = {}
        variant_trials: dict[str, list[TrialResult]] = {}
        for variant, spec in ablation_specs.items():
            trials = trials_of(partial(network_policy, spec, config.device, config.robot), spec.gate, ev)
            variant_trials[variant] = trials
            measured[variant] = build_report(trials, policy=variant)["behaviours"]
        ablation = ablation_table(measured, trials=ev.trials)
        print(format_table(ablation))
        main_variant = "rgbd" if "rgbd" in variant_trials else next(iter(variant_trials))
        trials, checkpoints = variant_trials[main_variant], [str(p) for _, p in config.ablation]
        chosen = ablation_specs[main_variant]
        label = f"ablation ({main_variant} shown)"
    elif candidates:
        trials, chosen, selection = _evaluate_candidates(trials_of, config, candidates)
        checkpoints = [str(c.checkpoint) for c in candidates]
        label = chosen.label if loaded is None else f"{chosen.label} [policy {loaded.sha256[:12]}]"
    elif config.policy_server is not None:
        make_remote = partial(remote_policy, config.policy_server, config.robot, config.server_timeout_s)
        trials = trials_of(make_remote, config.gate, ev)
        label = f"server {config.policy_server}" + (f" ({server['name']})" if server and server.get("name") else "")
    else:
        assert config.baseline is not None
        trials = trials_of(partial(baseline_policy, config.baseline, config.robot), config.gate, ev)
        label = config.baseline
    blending = None
    if config.blending > 0:
        from xbg.evaluate.blending import run_blending

        assert sim is not None
        if chosen is not None:
            policy, gate = network_policy(chosen, config.device, config.robot), chosen.gate
        elif config.policy_server is not None:
            policy, gate = remote_policy(config.policy_server, config.robot, config.server_timeout_s), config.gate
        else:
            policy, gate = baseline_policy(str(config.baseline), config.robot, sim), config.gate
        blending = run_blending(sim, policy, gate=gate, n_interactions=config.blending, seed=ev.seed_base,
                                appearance=ev.appearance)  # fmt: skip
    run_config = config.to_json()
    if loaded is not None:
        run_config["policy_sha256"] = loaded.sha256
        run_config["policy_spec"] = loaded.spec.to_json()
    report = build_report(trials, policy=label, checkpoints=checkpoints, config=run_config,
                          selection=selection, blending=blending, ablation=ablation)  # fmt: skip
    if config.record_failures:
        from xbg.evaluate.rerun_view import record_failures

        report["recordings"] = record_failures(report, config.out_dir, device=config.device)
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
