"""Every fault scenario passes with the default gate (see fault_scenarios.py for criteria)."""

from __future__ import annotations

import pytest

from fault_scenarios import SCENARIOS
from xbg.runtime.gate_config import GateConfig


def test_catalogue_has_at_least_25_scenarios() -> None:
    assert len(SCENARIOS) >= 25


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenario(name: str) -> None:
    SCENARIOS[name](GateConfig())
