"""One ``xbg run`` session: checkpoint -> runner, backend, gate, optional recorder -> the loop.

The CLI only parses arguments into ``SessionConfig`` and calls ``run_session``. The robot
spec follows the backend (``sim``: ``icub_sim``, ``yarp``: ``ergocub``) unless given, and the
checkpoint must have been trained for it (``load_checkpoint`` refuses otherwise, as it
refuses pickles and corrupted files).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from xbg.runtime.backend import Backend
from xbg.runtime.clock import Clock, MonotonicClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.loop import LoopConfig, LoopReport, run_loop
from xbg.runtime.recorder import SessionRecorder
from xbg.runtime.ensemble import load_runner
from xbg.runtime.runner import RunnerConfig
from xbg.runtime.stop import StopFlag
from xbg.runtime.yarp_backend import YarpConfig
from xbg.spec.robot import robot_spec
from xbg.spec.timing import DEFAULT_CHUNK_MIX, DEFAULT_SCHEDULE

DEFAULT_ROBOT = {"sim": "icub_sim", "yarp": "ergocub"}


@dataclass(frozen=True, kw_only=True)
class SessionConfig:
    checkpoint: Path | tuple[Path, ...]
    """One checkpoint directory, or several run as one ensemble (``EnsembleRunner``)."""
    walking_checkpoint: Path | None = None
    """A network whose walking values are sent instead of the checkpoint's (its joints are)."""
    walk_start_agree: float | None = None
    """With a walking checkpoint: from standing, a walk starts only when the checkpoint's own
    walking values ask for one too (``EnsembleRunner``)."""
    backend: Literal["sim", "yarp"] = "sim"
    robot: str | None = None
    behaviour: str = "handwave"
    seed: int = 0
    appearance: str = "train"
    record: Path | None = None
    episode_id: str | None = None
    device: str = "cpu"
    bf16: bool = False
    schedule: str = DEFAULT_SCHEDULE
    chunk_mix: str = DEFAULT_CHUNK_MIX
    torch_threads: int | None = 1
    """Intra-op threads for the network. 1 by default: on a shared 2-core CPU, 2 OpenMP
    threads made ticks ~8x slower (benchmarks/tick_latency.py); None keeps torch's choice."""
    loop: LoopConfig = field(default_factory=LoopConfig)
    gate: GateConfig = field(default_factory=GateConfig)
    yarp: YarpConfig = field(default_factory=YarpConfig)

    def __post_init__(self) -> None:
        if self.backend not in DEFAULT_ROBOT:
            raise ValueError(f"backend must be one of {sorted(DEFAULT_ROBOT)}, got {self.backend!r}")

    @property
    def robot_name(self) -> str:
        return self.robot or DEFAULT_ROBOT[self.backend]


def make_backend(config: SessionConfig, *, clock: Clock, image_size: int) -> Backend:
    spec = robot_spec(config.robot_name)
    if config.backend == "sim":
        from xbg.runtime.sim_backend import SimBackend

        return SimBackend.create(behaviour=config.behaviour, seed=config.seed, clock=clock,
                                 appearance=config.appearance, image_size=image_size)  # fmt: skip
    from xbg.runtime.yarp_backend import YarpBackend

    return YarpBackend(clock, spec=spec, config=config.yarp)


def run_session(
    config: SessionConfig,
    *,
    clock: Clock | None = None,
    stop: StopFlag | None = None,
    status: Callable[[str], None] = print,
    arm_request: Callable[[], bool] = lambda: False,
) -> LoopReport:
    """Load, connect, run until stopped; the recorder (if any) is finalised on every exit."""
    clock = clock or MonotonicClock()
    spec = robot_spec(config.robot_name)
    if config.torch_threads is not None:
        import torch

        torch.set_num_threads(config.torch_threads)
    runner_config = RunnerConfig(device=config.device, bf16=config.bf16, schedule=config.schedule,
                                 chunk_mix=config.chunk_mix)
    paths = (config.checkpoint,) if isinstance(config.checkpoint, Path) else tuple(config.checkpoint)
    walking = () if config.walking_checkpoint is None else (config.walking_checkpoint,)
    runner = load_runner(paths, walking_paths=walking, spec=spec, config=runner_config,
                         walk_start_agree=config.walk_start_agree)
    gate = SafetyGate(spec, config.gate)
    backend = make_backend(config, clock=clock, image_size=runner.image_size)
    recorder = None
    try:
        if config.record is not None:
            episode = config.episode_id or f"run-{config.backend}-{config.behaviour}-s{config.seed}-{time.strftime('%Y%m%dT%H%M%S')}"
            recorder = SessionRecorder(config.record, episode, spec=spec, image_size=runner.image_size,
                                       behaviour=config.behaviour if config.backend == "sim" else None,
                                       meta={"checkpoint": "+".join(map(str, paths)), "backend": config.backend,
                                             **({"walking_checkpoint": str(walking[0]),
                                                "walk_start_agree": config.walk_start_agree} if walking else {}),
                                             "seed": config.seed})  # fmt: skip
        return run_loop(backend, runner, gate, clock=clock, config=config.loop, stop=stop,
                        recorder=recorder, arm_request=arm_request, status=status)  # fmt: skip
    finally:
        backend.close()
