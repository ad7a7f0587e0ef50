"""One ``xbg run`` session: policy file -> runner, backend, gate, optional recorder -> the loop.

The CLI only parses arguments into ``SessionConfig`` and calls ``run_session``. The policy
file (``xbg.runtime.policy_spec``) decides the networks, the runner's schedule and the gate,
so the robot runs exactly what ``xbg eval --policy`` measured. The robot spec follows the
backend (``sim``: ``icub_sim``, ``yarp``: ``ergocub``) unless given, and the checkpoints must
have been trained for it (``load_checkpoint`` refuses otherwise, as it refuses pickles and
corrupted files). The simulator runs on a clock that advances exactly one period per tick,
as in evaluation (``FakeClock``); the robot on the wall clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from xbg.runtime.backend import Backend
from xbg.runtime.clock import Clock, FakeClock, MonotonicClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.loop import LoopConfig, LoopReport, Tick, run_loop
from xbg.runtime.policy_spec import build_runner, load_policy, trained_depth_model
from xbg.runtime.recorder import SessionRecorder
from xbg.runtime.runner import compute_path
from xbg.runtime.stop import StopFlag
from xbg.runtime.yarp_backend import YarpConfig
from xbg.spec.robot import robot_spec

DEFAULT_ROBOT = {"sim": "icub_sim", "yarp": "ergocub"}


@dataclass(frozen=True, kw_only=True)
class SessionConfig:
    policy: Path
    """The policy file (or a directory holding ``policy.json``)."""
    backend: Literal["sim", "yarp"] = "sim"
    robot: str | None = None
    behaviour: str = "handwave"
    seed: int = 0
    appearance: str = "train"
    record: Path | None = None
    episode_id: str | None = None
    device: str = "cpu"
    torch_threads: int | None = 1
    """Intra-op threads for the network. 1 by default: on a shared 2-core CPU, 2 OpenMP
    threads made ticks ~8x slower (benchmarks/tick_latency.py); None keeps torch's choice."""
    loop: LoopConfig = field(default_factory=LoopConfig)
    yarp: YarpConfig = field(default_factory=YarpConfig)

    def __post_init__(self) -> None:
        if self.backend not in DEFAULT_ROBOT:
            raise ValueError(f"backend must be one of {sorted(DEFAULT_ROBOT)}, got {self.backend!r}")

    @property
    def robot_name(self) -> str:
        return self.robot or DEFAULT_ROBOT[self.backend]


def make_backend(config: SessionConfig, *, clock: Clock, image_size: int, depth_model: str = "exact") -> Backend:
    """The session's backend; a simulated one renders at ``image_size`` px with ``depth_model``."""
    spec = robot_spec(config.robot_name)
    if config.backend == "sim":
        from xbg.runtime.sim_backend import SimBackend

        return SimBackend.create(behaviour=config.behaviour, seed=config.seed, clock=clock,
                                 appearance=config.appearance, image_size=image_size, depth_model=depth_model)  # fmt: skip
    from xbg.runtime.yarp_backend import YarpBackend

    return YarpBackend(clock, spec=spec, config=config.yarp)


def run_session(
    config: SessionConfig,
    *,
    clock: Clock | None = None,
    stop: StopFlag | None = None,
    status: Callable[[str], None] = print,
    arm_request: Callable[[], bool] = lambda: False,
    on_tick: Callable[[Tick], None] | None = None,
) -> LoopReport:
    """Load, connect, run until stopped; the recorder (if any) is finalised on every exit."""
    loop = config.loop
    if clock is None:
        clock = FakeClock() if config.backend == "sim" else MonotonicClock()
    if isinstance(clock, FakeClock):
        loop = replace(loop, guard_deadline_s=None)  # a simulated clock never runs late
    spec = robot_spec(config.robot_name)
    if config.torch_threads is not None:
        import torch

        torch.set_num_threads(config.torch_threads)
    policy = load_policy(config.policy)
    status(f"policy {policy.label}: {policy.spec.label}, schedule {policy.spec.schedule}")
    runner = build_runner(policy.spec, device=config.device, robot=spec)
    shared = ", one backbone shared by the networks" if getattr(runner, "shares_backbone", False) else ""
    status(f"network: {compute_path(runner.config)}{shared}")
    gate = SafetyGate(spec, policy.spec.gate)
    depth_model = "exact"
    if config.backend == "sim":  # a simulated camera gives the depth the network was trained on, as evaluation does
        depth_model = trained_depth_model(policy.spec.checkpoint) or "exact"
        status(f"simulated depth: {depth_model}")
    backend = make_backend(config, clock=clock, image_size=runner.image_size, depth_model=depth_model)
    recorder = None
    try:
        if config.record is not None:
            episode = config.episode_id or f"run-{config.backend}-{config.behaviour}-s{config.seed}-{time.strftime('%Y%m%dT%H%M%S')}"
            recorder = SessionRecorder(config.record, episode, spec=spec, image_size=runner.image_size,
                                       behaviour=config.behaviour if config.backend == "sim" else None,
                                       meta={"policy": str(policy.path), "policy_sha256": policy.sha256,
                                             "backend": config.backend, "seed": config.seed})  # fmt: skip
        return run_loop(backend, runner, gate, clock=clock, config=loop, stop=stop, recorder=recorder,
                        arm_request=arm_request, status=status, on_tick=on_tick)  # fmt: skip
    finally:
        backend.close()
