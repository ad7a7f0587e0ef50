"""Fakes for the loop tests: a scriptable robot, a scripted policy, and a trace of commands.

Everything runs on a ``FakeClock``: the loop's pacer advances it, the fake policy can advance
it to simulate a slow inference, and no wall-clock time decides anything.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from rt_helpers import SPEC, home_rad, observation
from xbg.runtime.backend import BackendWriteError
from xbg.spec.control import Observation
from xbg.runtime.clock import FakeClock
from xbg.runtime.gate import Command, SafetyGate
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.loop import LoopConfig, LoopReport, run_loop
from xbg.runtime.runner import RunnerFrame

ObsFault = Callable[[int, Observation], Observation]
"""(tick, fresh observation) -> what the backend returns (may raise)."""


class FakeRobot:
    """A perfectly tracking robot whose reads and writes can be faulted per tick."""

    def __init__(self, clock: FakeClock, *, q0_rad: np.ndarray | None = None, obs_fault: ObsFault | None = None,
                 write_fault: Callable[[int], str | None] | None = None) -> None:
        self.clock = clock
        self.q_rad = home_rad() if q0_rad is None else np.asarray(q0_rad, np.float64).copy()
        self.obs_fault = obs_fault
        self.write_fault = write_fault
        self.tick = -1
        self.sent: list[tuple[int, np.ndarray, np.ndarray]] = []
        """(tick, joint_ref_rad, walk_goal) of every write that reached the robot."""
        self.goal_sent: list[tuple[int, np.ndarray]] = []

    def read(self) -> Observation:
        self.tick += 1
        obs = observation(self.clock.now_s(), q_rad=self.q_rad, seed=self.tick)
        return obs if self.obs_fault is None else self.obs_fault(self.tick, obs)

    def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        fault = None if self.write_fault is None else self.write_fault(self.tick)
        if fault == "all":
            raise BackendWriteError("joint port closed")
        self.q_rad = np.asarray(joint_ref_rad, np.float64).copy()  # the joint part went out
        self.sent.append((self.tick, self.q_rad.copy(), np.asarray(walk_goal, np.float64).copy()))
        if fault == "goal":
            raise BackendWriteError("goal port write failed after the joint part was applied")
        self.goal_sent.append((self.tick, np.asarray(walk_goal, np.float64).copy()))

    def close(self) -> None:
        pass


class ScriptedPolicy:
    """``infer`` returns ``script(tick)``; ``slow_s(tick)`` advances the clock first; ``boom``
    ticks raise like a CUDA OOM."""

    def __init__(self, clock: FakeClock, script: Callable[[int], np.ndarray | None], *,
                 slow_s: Callable[[int], float] | None = None, boom: frozenset[int] = frozenset()) -> None:
        self.clock = clock
        self.script = script
        self.slow_s = slow_s
        self.boom = boom
        self.calls: list[int] = []
        self.robot: FakeRobot | None = None

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, prepared: RunnerFrame) -> np.ndarray | None:
        tick = -1 if self.robot is None else self.robot.tick
        self.calls.append(tick)
        if self.slow_s is not None:
            self.clock.advance(self.slow_s(tick))
        if tick in self.boom:
            raise RuntimeError("CUDA out of memory (simulated)")
        return self.script(tick)


def target(q_rad: np.ndarray, walk: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    return np.concatenate([q_rad, np.asarray(walk, np.float64)])


@dataclass(kw_only=True)
class Trace:
    report: LoopReport
    robot: FakeRobot
    gate: SafetyGate
    commands: list[Command] = field(default_factory=list)

    def modes(self) -> list[str]:
        return [c.mode for c in self.commands]

    def hold_ticks(self) -> list[int]:
        """Ticks that did not pass the policy, except the arming tick (first command = measured)."""
        return [i for i, c in enumerate(self.commands) if c.mode != "ACTIVE" and c.reasons != ("armed",)]

    def joints(self) -> np.ndarray:
        return np.stack([q for _, q, _ in self.robot.sent])

    def walks(self) -> np.ndarray:
        return np.stack([w for _, _, w in self.robot.sent])


def run(
    config: GateConfig,
    *,
    ticks: int,
    script: Callable[[int], np.ndarray | None] = lambda t: target(home_rad()),
    obs_fault: ObsFault | None = None,
    write_fault: Callable[[int], str | None] | None = None,
    slow_s: Callable[[int], float] | None = None,
    boom: frozenset[int] = frozenset(),
    q0_rad: np.ndarray | None = None,
    arm_request: Callable[[], bool] = lambda: False,
    clock: FakeClock | None = None,
) -> Trace:
    """Run the real loop and gate against the fakes for ``ticks`` ticks; one command per tick.

    The deadline-guard thread is off here (it is tested on its own, deterministically), so
    every write comes from the loop thread."""
    clock = clock or FakeClock(100.0)
    robot = FakeRobot(clock, q0_rad=q0_rad, obs_fault=obs_fault, write_fault=write_fault)
    policy = ScriptedPolicy(clock, script, slow_s=slow_s, boom=boom)
    policy.robot = robot
    gate = SafetyGate(SPEC, config)
    trace = Trace(report=LoopReport(), robot=robot, gate=gate)
    trace.report = run_loop(robot, policy, gate, clock=clock, config=LoopConfig(max_ticks=ticks, guard_deadline_s=None),
                            arm_request=arm_request, status=lambda s: None, on_tick=lambda t: t.command is None or trace.commands.append(t.command))
    return trace


def restamp(obs: Observation, **stamps: float) -> Observation:
    return replace(obs, **stamps)
