"""FI-13 with a forward pass that really hangs: the guard thread sends HOLD while it hangs.

Deterministic: the hung inference only returns once the robot has received the guard's HOLD
(an Event), so the test passes only if the guard fired during the hang; the 10 s wait is
just a bound for a broken guard.
"""

from __future__ import annotations

import threading

import numpy as np

from rt_fakes import FakeRobot, ScriptedPolicy, target
from rt_helpers import SPEC, home_rad
from xbg.runtime.clock import FakeClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.loop import LoopConfig, run_loop


def test_hung_inference_gets_a_hold_from_the_guard_thread() -> None:
    clock = FakeClock(0.0)
    hold_seen = threading.Event()

    class Robot(FakeRobot):
        def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
            super().send(joint_ref_rad, walk_goal)
            if threading.current_thread() is not threading.main_thread():
                hold_seen.set()

    robot = Robot(clock)

    class Hangs(ScriptedPolicy):
        def infer(self, prepared):  # type: ignore[no-untyped-def]
            out = super().infer(prepared)
            if robot.tick == 10:
                clock.advance(0.5)  # the forward pass has now run 500 ms on the loop clock ...
                assert hold_seen.wait(10.0), "the guard never sent HOLD during the hang"  # ... and is stuck
            return out

    policy = Hangs(clock, lambda k: target(home_rad() + 0.2, (0.9, 0.0, 0.0)))
    policy.robot = robot
    modes: list[str] = []
    report = run_loop(robot, policy, SafetyGate(SPEC), clock=clock, config=LoopConfig(max_ticks=20),
                      status=lambda s: None, on_tick=lambda t: t.command is None or modes.append(t.command.mode))
    guard_writes = [(k, q, w) for k, q, w in robot.sent if k == 10]
    assert len(guard_writes) == 2, "expected the guard's HOLD then the loop's own HOLD on tick 10"
    _, q_guard, w_guard = guard_writes[0]
    np.testing.assert_array_equal(w_guard, np.zeros(3))
    np.testing.assert_array_equal(q_guard, robot.sent[[k for k, _, _ in robot.sent].index(10) - 1][1])
    assert modes[10] != "ACTIVE", "the late result must be discarded"
    assert report.counters["deadline_guard_holds"] == 1 and report.counters["deadline_missed"] == 1
