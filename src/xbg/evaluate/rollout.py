"""Closed-loop trials: a policy drives the simulated robot at 30 Hz on fresh seeded scenes.

The simulator is reached through the small ``Simulation`` protocol (bound to ``xbg.sim`` in
``sim_adapter``), so this loop is the same for every policy and is tested on its own. Time
is simulated time: one ``step`` is one 33.3 ms camera frame, whatever the wall clock does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from PIL import Image

from xbg.evaluate.belief import BeliefLog, ReadsBehaviour
from xbg.evaluate.policy import Policy
from xbg.evaluate.trial import TrialResult
from xbg.spec.behaviours import BEHAVIOURS, INTERACTIVE
from xbg.spec.errors import XbgError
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


class Simulation(Protocol):
    """What a trial needs from the simulator: scenes, reset/step at 30 Hz, and a score."""

    def scene(self, behaviour: str, seed: int, appearance: str) -> Any: ...

    def duration_s(self, scene: Any) -> float: ...

    def cue_s(self, scene: Any) -> float:
        """When the scene's (first) request becomes visible [s]."""
        ...

    @property
    def env(self) -> Any: ...

    def reset(self, scene: Any) -> Any: ...

    def step(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> Any: ...

    def score(self) -> Outcome:
        """Score the trial run since the last ``reset`` with the simulator's predicates."""
        ...


@dataclass(frozen=True, kw_only=True)
class EvalConfig:
    """One evaluation: which scenes, how many trials, which humans.

    ``behaviours`` may include ``idle``/``passerby`` (false-trigger scenes). Seeds are
    ``seed_base + behaviour_id * 1e6 + trial``: fresh per trial, identical across
    checkpoints, so candidates are compared on the same scenes.
    """

    behaviours: tuple[str, ...] = BEHAVIOURS
    trials: int = 30
    appearance: str = "heldout"
    seed_base: int = EVAL_SEED_BASE
    thumbnails: int = 5
    thumbnail_px: int = 64

    def __post_init__(self) -> None:
        unknown = set(self.behaviours) - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours {sorted(unknown)}; known: {', '.join(BEHAVIOURS)}")
        if not 0 < self.trials < SEEDS_PER_BEHAVIOUR:
            raise ValueError(f"trials must be in 1..{SEEDS_PER_BEHAVIOUR - 1}, got {self.trials}")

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


@dataclass(frozen=True, kw_only=True)
class Drive:
    """What a run of ticks leaves besides the simulator's log: ``thumbnails`` head-camera
    frames spread evenly over the run, and the policy's behaviour readings (empty: it has none)."""

    frames: list[np.ndarray]
    beliefs: BeliefLog


def drive(sim: Simulation, policy: Policy, scene: Any, *, n_steps: int, thumbnails: int, thumbnail_px: int) -> Drive:
    """Reset ``sim`` to ``scene`` and run ``n_steps`` 30 Hz ticks of ``policy``."""
    keep = set(np.linspace(0, n_steps - 1, thumbnails).round().astype(int).tolist()) if thumbnails else set()
    obs = sim.reset(scene)
    policy.reset(scene=scene, env=sim.env)
    frames = []
    beliefs = BeliefLog()
    reads = isinstance(policy, ReadsBehaviour)
    for step in range(n_steps):
        if step in keep:
            frames.append(thumbnail(obs.rgb, thumbnail_px))
        joint_ref_rad, walk_goal = policy.act(obs)
        if reads:
            beliefs.add(float(obs.time_s), policy.behaviour_belief())
        obs = sim.step(np.asarray(joint_ref_rad, np.float64), np.asarray(walk_goal, np.float64))
    return Drive(frames=frames, beliefs=beliefs)


def run_trial(sim: Simulation, policy: Policy, *, behaviour: str, seed: int, config: EvalConfig) -> TrialResult:
    """Run one scene to its end with ``policy`` in the loop and score it."""
    scene = sim.scene(behaviour, seed, config.appearance)
    n_steps = max(1, int(round(sim.duration_s(scene) * TIMING.camera_hz)))
    run = drive(sim, policy, scene, n_steps=n_steps, thumbnails=config.thumbnails, thumbnail_px=config.thumbnail_px)
    outcome = sim.score()
    return TrialResult(
        behaviour=behaviour,
        seed=seed,
        success=bool(outcome.success),
        reason=str(outcome.reason),
        response_time_s=None if outcome.response_time_s is None else float(outcome.response_time_s),
        duration_s=n_steps / TIMING.camera_hz,
        policy=policy.name,
        appearance=config.appearance,
        detail=str(outcome.detail),
        belief=run.beliefs.summary(read_from_s=sim.cue_s(scene)),
        frames=tuple(run.frames),
    )


def trial_seeds(config: EvalConfig) -> list[tuple[str, int]]:
    """(behaviour, scene seed) of every trial of ``config``, in the order they are run."""
    return [(b, eval_seed(b, i, base=config.seed_base)) for b in config.behaviours for i in range(config.trials)]


def evaluate_policy(sim: Simulation, policy: Policy, config: EvalConfig, *, progress: bool = True) -> list[TrialResult]:
    """``config.trials`` trials of every behaviour in ``config.behaviours``, in that order
    (``xbg.evaluate.workers`` runs the same trials in several processes)."""
    from tqdm import tqdm

    jobs = trial_seeds(config)
    results = []
    with tqdm(total=len(jobs), desc=f"eval {policy.name}", unit="trial", disable=not progress) as bar:
        for behaviour, seed in jobs:
            result = run_trial(sim, policy, behaviour=behaviour, seed=seed, config=config)
            results.append(result)
            bar.set_postfix_str(f"{behaviour} {result.reason}")
            bar.update()
    return results
