"""The loop's once-a-second status line says what the network reads, when it has a behaviour head."""

from __future__ import annotations

import numpy as np

from rt_fakes import FakeRobot
from rt_helpers import SPEC, tiny_model, tiny_stats
from xbg.runtime.clock import FakeClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.loop import LoopConfig, run_loop
from xbg.runtime.runner import PolicyRunner
from xbg.spec.behaviours import BEHAVIOURS


def _status_lines(runner: PolicyRunner) -> list[tuple[str, np.ndarray | None]]:
    """Each status line with the runner's belief when it was printed."""
    clock = FakeClock(100.0)
    lines: list[tuple[str, np.ndarray | None]] = []
    run_loop(FakeRobot(clock), runner, SafetyGate(SPEC), clock=clock,
             status=lambda line: lines.append((line, runner.latest_belief)),
             config=LoopConfig(max_ticks=40, guard_deadline_s=None, status_every_s=0.5))  # fmt: skip
    assert len(lines) >= 2
    return lines


def test_a_runner_with_a_behaviour_head_reports_its_reading() -> None:
    runner = PolicyRunner(tiny_model(behaviour_classes=len(BEHAVIOURS)), tiny_stats(), SPEC)
    for line, belief in _status_lines(runner):
        assert belief is not None
        assert line.endswith(f" reads={BEHAVIOURS[int(belief.argmax())]} {belief.max():.2f}")


def test_a_runner_without_one_reports_no_reading() -> None:
    assert not any("reads=" in line for line, _ in _status_lines(PolicyRunner(tiny_model(), tiny_stats(), SPEC)))
