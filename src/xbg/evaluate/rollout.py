"""Closed-loop trials: a policy drives the simulated robot at 30 Hz on fresh seeded scenes.

A trial is the robot's own loop (``xbg.runtime.loop.run_loop``: watchdog, policy, safety
gate, backend) over the simulator's ``Backend``, on a clock that advances exactly 1/30 s per
tick, so the outcome does not depend on how fast the computer runs it; thumbnails and
behaviour readings are observers of the loop. The simulator is reached through the small
``Simulation`` protocol (bound to ``xbg.sim`` in ``sim_adapter``), so trials are tested on a
toy simulation too.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from PIL import Image

from xbg.evaluate.belief import BeliefLog
from xbg.evaluate.trial import TrialResult
from xbg.runtime.backend import Backend
from xbg.runtime.clock import Clock, FakeClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.loop import LoopConfig, LoopReport, Tick, run_loop
from xbg.spec.behaviours import BEHAVIOURS, INTERACTIVE
from xbg.spec.control import Policy
from xbg.spec.errors import XbgError
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING

EVAL_SEED_BASE = 900_000_000
"""Evaluation scene seeds start here; demonstration generation uses small seeds, and
``check_disjoint`` verifies it against a dataset's recorded seeds."""
SEEDS_PER_BEHAVIOUR = 1_000_000


class SeedOverlapError(XbgError):
    """An evaluation scene seed was also used to generate training demonstrations."""


class Outcome(Protocol):
    success: bool
    reason: str
    response_time_s: float | None
    detail: str  # why it failed, in numbers ("" on success)
    measures: dict[str, float]  # continuous measures of how it was carried out (xbg.sim.measures)


class Simulation(Protocol):
    """What a trial needs from the simulator: scenes, a backend over the world reset to one,
    and a score of what happened since."""

    spec: RobotSpec

    def scene(self, behaviour: str, seed: int, appearance: str) -> Any: ...

    def duration_s(self, scene: Any) -> float: ...

    def cue_s(self, scene: Any) -> float:
        """When the scene's (first) request becomes visible [s]."""
        ...

    @property
    def current_scene(self) -> Any:
        """The scene of the last ``backend`` call (None before): privileged policies read it."""
        ...

    def backend(self, scene: Any, *, clock: Clock) -> Backend:
        """The world reset to ``scene``, as the loop's ``Backend`` stamped with ``clock``."""
        ...

    def score(self) -> Outcome:
        """Score the trial run since the last ``backend`` with the simulator's predicates."""
        ...


PolicyFactory = Callable[["Simulation"], Policy]
"""Makes a policy for a simulator (reference policies read the scene from it; networks ignore it)."""


@dataclass(frozen=True, kw_only=True)
class EvalConfig:
    """One evaluation: which scenes, how many trials, which humans.

    ``behaviours`` may include ``idle``/``passerby`` (false-trigger scenes). Seeds are
    ``seed_base + behaviour_id * 1e6 + trial``: fresh per trial, identical across
    checkpoints, so candidates are compared on the same scenes. ``operator_gap_every``: every
    this many frames the scripted operator labels the next second from where the policy is,
    and each trial's measures say how far the policy went from it
    (``sim_adapter.OperatorGap``; 0: off; the simulator's ``Simulation`` only).
    """

    behaviours: tuple[str, ...] = BEHAVIOURS
    trials: int = 30
    appearance: str = "heldout"
    seed_base: int = EVAL_SEED_BASE
    thumbnails: int = 5
    thumbnail_px: int = 64
    operator_gap_every: int = 0

    def __post_init__(self) -> None:
        unknown = set(self.behaviours) - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours {sorted(unknown)}; known: {', '.join(BEHAVIOURS)}")
        if not 0 < self.trials < SEEDS_PER_BEHAVIOUR:
            raise ValueError(f"trials must be in 1..{SEEDS_PER_BEHAVIOUR - 1}, got {self.trials}")
        if self.operator_gap_every < 0:
            raise ValueError(f"operator_gap_every must be >= 0 (0: off), got {self.operator_gap_every}")

    @property
    def interactive(self) -> tuple[str, ...]:
        return tuple(b for b in self.behaviours if b in INTERACTIVE)


def eval_seed(behaviour: str, trial: int, *, base: int = EVAL_SEED_BASE) -> int:
    return base + BEHAVIOURS.index(behaviour) * SEEDS_PER_BEHAVIOUR + trial


def check_disjoint(eval_seeds: Sequence[int], training_seeds: Sequence[int]) -> None:
    """Raise ``SeedOverlapError`` if any evaluation scene was a training scene."""
    shared = sorted(set(eval_seeds) & set(training_seeds))
    if shared:
        raise SeedOverlapError(f"{len(shared)} evaluation seeds were used in training, e.g. {shared[:5]}")


def thumbnail(rgb: np.ndarray, size_px: int) -> np.ndarray:
    """u8 (H, W, 3) -> u8 (size_px, size_px * W // H, 3), for the report's frame strip."""
    h, w = rgb.shape[:2]
    img = Image.fromarray(np.asarray(rgb, np.uint8)).resize((max(1, size_px * w // h), size_px), Image.BILINEAR)
    return np.asarray(img)


def n_steps(sim: Simulation, scene: Any) -> int:
    """30 Hz steps of the world a scene runs for."""
    return max(1, int(round(sim.duration_s(scene) * TIMING.camera_hz)))


def drive(sim: Simulation, policy: Policy, scene: Any, *, gate: GateConfig,
          on_tick: Callable[[Tick], None] | None = None, ticks: int | None = None) -> LoopReport:
    """Reset the world to ``scene`` and the policy, then run the loop for the scene's steps.

    Tick k reads frame k (frame 0 is the reset) and sends the command that acts during step
    k + 1, so ``n_steps`` steps take ``n_steps + 1`` ticks; the last tick's command falls after
    the scene's end. ``ticks`` runs fewer (a trace of a shorter recording).
    """
    clock = FakeClock()
    backend = sim.backend(scene, clock=clock)
    policy.reset()
    config = LoopConfig(max_ticks=n_steps(sim, scene) + 1 if ticks is None else ticks, status_every_s=math.inf,
                        guard_deadline_s=None)  # the simulated clock never runs late: no deadline thread
    return run_loop(backend, policy, SafetyGate(sim.spec, gate), clock=clock, config=config, status=lambda _: None,
                    on_tick=on_tick)


def run_trial(sim: Simulation, policy: Policy, *, behaviour: str, seed: int, config: EvalConfig,
              gate: GateConfig) -> TrialResult:
    """Run one scene to its end with ``policy`` in the loop and score it."""
    scene = sim.scene(behaviour, seed, config.appearance)
    steps = n_steps(sim, scene)
    keep = set(np.linspace(0, steps - 1, config.thumbnails).round().astype(int).tolist()) if config.thumbnails else set()
    frames: list[np.ndarray] = []
    beliefs = BeliefLog()
    gap = None
    if config.operator_gap_every:
        standing_by = getattr(sim, "operator_gap", None)  # the real simulator's (SimAdapter), not the protocol's
        if standing_by is None:
            raise ValueError(f"operator_gap_every needs the simulator's scripted operator; {type(sim).__name__} has none")
        gap = standing_by(scene, every_frames=config.operator_gap_every)

    def observe(tick: Tick) -> None:
        if tick.obs is None:
            return
        if gap is not None:
            gap.observe()
        if tick.index in keep:
            frames.append(thumbnail(tick.obs.rgb, config.thumbnail_px))
        frame_time_s = tick.obs.camera_stamp_s if tick.obs.frame_time_s is None else tick.obs.frame_time_s
        beliefs.add(frame_time_s, tick.belief)

    drive(sim, policy, scene, gate=gate, on_tick=observe)
    outcome = sim.score()
    return TrialResult(
        behaviour=behaviour,
        seed=seed,
        success=bool(outcome.success),
        reason=str(outcome.reason),
        response_time_s=None if outcome.response_time_s is None else float(outcome.response_time_s),
        duration_s=steps / TIMING.camera_hz,
        policy=policy.name,
        appearance=config.appearance,
        detail=str(outcome.detail),
        measures={**outcome.measures, **({} if gap is None else gap.measures())},
        belief=beliefs.summary(read_from_s=sim.cue_s(scene)),
        frames=tuple(frames),
    )


def trial_seeds(config: EvalConfig) -> list[tuple[str, int]]:
    """(behaviour, scene seed) of every trial of ``config``, in the order they are run."""
    return [(b, eval_seed(b, i, base=config.seed_base)) for b in config.behaviours for i in range(config.trials)]


def evaluate_policy(sim: Simulation, policy: Policy, config: EvalConfig, *, gate: GateConfig,
                    progress: bool = True) -> list[TrialResult]:
    """``config.trials`` trials of every behaviour in ``config.behaviours``, in that order
    (``xbg.evaluate.workers`` runs the same trials in several processes)."""
    from tqdm import tqdm

    jobs = trial_seeds(config)
    results = []
    with tqdm(total=len(jobs), desc=f"eval {policy.name}", unit="trial", disable=not progress) as bar:
        for behaviour, seed in jobs:
            result = run_trial(sim, policy, behaviour=behaviour, seed=seed, config=config, gate=gate)
            results.append(result)
            bar.set_postfix_str(f"{behaviour} {result.reason}")
            bar.update()
    return results
