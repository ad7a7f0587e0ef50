"""R-28: switching off any single protection makes at least one fault scenario fail."""

from __future__ import annotations

import pytest

from fault_scenarios import SCENARIOS
from xbg.runtime.gate_config import PROTECTIONS, GateConfig


@pytest.mark.parametrize("protection", PROTECTIONS)
def test_disabling_a_protection_is_detected(protection: str) -> None:
    config = GateConfig().without(protection)
    caught = []
    for name, scenario in sorted(SCENARIOS.items()):
        try:
            scenario(config)
        except Exception:  # a failed assertion or a crash: either way the suite notices
            caught.append(name)
            break
    assert caught, f"no scenario notices that {protection!r} is off"
