"""Measure the expert's success rate per behaviour (scoring runs: no rendering)."""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

from xbg.sim.env import SimEnv
from xbg.sim.expert import Expert
from xbg.sim.predicates import score
from xbg.sim.scene import Scene


@dataclass(frozen=True, kw_only=True)
class ExpertCheckConfig:
    behaviours: tuple[str, ...]
    seeds: int = 10
    first_seed: int = 0
    appearance: str = "train"


def check_expert(config: ExpertCheckConfig) -> dict[str, Any]:
    """``{behaviour: {"trials", "success_rate", "reasons", "mean_response_s"}, "wall_s": ...}``."""
    env = SimEnv(render=False)
    report: dict[str, Any] = {}
    start = time.perf_counter()
    for behaviour in config.behaviours:
        reasons: Counter[str] = Counter()
        responses = []
        for seed in range(config.first_seed, config.first_seed + config.seeds):
            scene = Scene.sample(behaviour, seed, appearance=config.appearance)  # type: ignore[arg-type]
            env.reset(scene)
            expert = Expert(scene)
            for _ in range(scene.n_frames - 1):
                env.step(*expert.act(env))
            outcome = score(scene, env.trial_log())
            reasons[outcome.reason] += 1
            if outcome.success and outcome.response_time_s is not None:
                responses.append(outcome.response_time_s)
        report[behaviour] = {
            "trials": config.seeds,
            "success_rate": reasons["ok"] / config.seeds,
            "reasons": dict(reasons),
            "mean_response_s": sum(responses) / len(responses) if responses else None,
        }
    report["wall_s"] = round(time.perf_counter() - start, 1)
    env.close()
    return report
