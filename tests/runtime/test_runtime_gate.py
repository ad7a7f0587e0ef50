"""Gate properties under generated adversarial outputs (R-01, R-02, R-03, R-05, R-06)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rt_helpers import SPEC, home_rad
from xbg.runtime.gate import ACTIVE, SafetyGate
from xbg.runtime.gate_config import GateConfig

LO, HI = SPEC.limits_rad()
CFG = GateConfig()
CAP = CFG.vel_fraction * np.asarray(SPEC.vel_max_rad_s) * CFG.dt_s
DT = CFG.dt_s
SEQ = 50
EXAMPLES = 220  # 220 sequences x 50 outputs = 11,000 generated outputs per run (R-01: >= 10,000)

KINDS = ("finite", "nan_some", "nan_all", "inf", "huge", "beyond_limits", "jump", "wrong_length", "mixed")


def _adversarial(kind: str, seed: int, scale: float) -> np.ndarray:
    """One generated network output of the given kind (hypothesis picks kind, seed, scale)."""
    rng = np.random.default_rng(seed)
    out = np.concatenate([LO + rng.random(21) * (HI - LO), rng.uniform(-1, 1, 3)])
    if kind == "nan_some":
        out[rng.integers(0, 24, rng.integers(1, 6))] = np.nan
    elif kind == "nan_all":
        out[:] = np.nan
    elif kind == "inf":
        out[rng.integers(0, 24, rng.integers(1, 24))] = np.inf * rng.choice([-1, 1])
    elif kind == "huge":
        out = rng.choice([-1.0, 1.0], 24) * 10.0 ** rng.uniform(3, 300, 24)
    elif kind == "beyond_limits":
        out[:21] = np.where(rng.random(21) < 0.5, LO - scale, HI + scale)
        out[21:] *= 1 + 10 * scale
    elif kind == "jump":
        out[:21] += rng.choice([-1.0, 1.0], 21) * scale * 5
    elif kind == "wrong_length":
        out = rng.normal(0, scale, int(rng.choice([0, 1, 23, 25, 48])))
    elif kind == "mixed":
        out[rng.random(24) < 0.3] = rng.choice([np.nan, np.inf, -np.inf, 1e30, -1e30, -0.0])
    return out


_output = st.builds(_adversarial, st.sampled_from(KINDS), st.integers(0, 2**32 - 1), st.floats(0.0, 2.0))


def _armed_gate(q0: np.ndarray) -> SafetyGate:
    gate = SafetyGate(SPEC, CFG)
    gate.arm(q0)
    return gate


@settings(max_examples=EXAMPLES, deadline=None)
@given(outputs=st.lists(_output, min_size=SEQ, max_size=SEQ), start=st.floats(0.0, 1.0))
def test_generated_outputs_never_produce_unsafe_commands(outputs: list[np.ndarray], start: float) -> None:
    q0 = LO + CFG.margin_rad + start * (HI - LO - 2 * CFG.margin_rad)
    gate = _armed_gate(q0)
    last_q, last_w = q0, np.zeros(3)
    for k, out in enumerate(outputs):
        cmd = gate.step(now_s=k * DT, proposal=out)
        assert cmd is not None
        q, w = cmd.joint_ref_rad, cmd.walk_goal
        assert q.shape == (21,) and w.shape == (3,)
        assert np.isfinite(q).all() and np.isfinite(w).all(), "R-01"
        assert (q >= LO + CFG.margin_rad - 1e-12).all() and (q <= HI - CFG.margin_rad + 1e-12).all(), "R-02"
        assert (np.abs(q - last_q) <= CAP + 1e-12).all(), "R-03"
        assert (np.abs(w) <= 1.0).all(), "R-06 clip"
        assert ((w == 0) | (np.abs(w) >= CFG.walk_deadband) | (np.abs(w - last_w) <= CFG.walk_slew_per_cycle + 1e-12)).all()
        if cmd.mode == ACTIVE:
            assert (np.abs(w - last_w) <= CFG.walk_slew_per_cycle + 1e-12).all(), "R-06 slew"
        else:
            assert np.all(w == 0), "HOLD must zero the walking goal"
        last_q, last_w = q, w


@settings(max_examples=50, deadline=None)
@given(delta=arrays(np.float64, 21, elements=st.floats(-0.25, 0.25)))  # inside every joint's envelope
def test_step_cap_preserves_direction(delta: np.ndarray) -> None:
    q0 = home_rad()
    gate = _armed_gate(q0)
    gate.step(now_s=0.0, proposal=np.concatenate([q0, np.zeros(3)]))  # the arming tick
    cmd = gate.step(now_s=DT, proposal=np.concatenate([q0 + delta, np.zeros(3)]))
    assert cmd is not None
    step = cmd.joint_ref_rad - q0
    assert (np.abs(step) <= CAP + 1e-12).all()
    ratio = np.min(np.where(np.abs(delta) > CAP, CAP / np.maximum(np.abs(delta), 1e-300), 1.0))
    np.testing.assert_allclose(step, delta * min(1.0, ratio), atol=1e-12)


def test_safe_output_passes_unchanged() -> None:
    q0 = home_rad()
    gate = _armed_gate(q0)
    gate.step(now_s=0.0, proposal=np.concatenate([q0, np.zeros(3)]))
    safe = np.concatenate([q0 + 0.5 * CAP, [0.05, 0.0, 0.0]])  # walking 0.05 < dead-band -> 0 anyway
    cmd = gate.step(now_s=DT, proposal=safe)
    assert cmd is not None and cmd.mode == ACTIVE and cmd.reasons == ("walk_deadband",)
    np.testing.assert_array_equal(cmd.joint_ref_rad, safe[:21])


def test_rearm_restarts_from_measured_position() -> None:
    gate = _armed_gate(home_rad())
    for k in range(40):
        gate.step(now_s=k * DT, proposal=np.concatenate([HI, np.ones(3)]))
    gate.disarm("operator")
    assert not gate.armed
    moved = home_rad() - 0.8 * (home_rad() - LO)
    gate.arm(moved)
    cmd = gate.step(now_s=2.0, proposal=np.concatenate([HI, np.ones(3)]))
    assert cmd is not None
    np.testing.assert_allclose(cmd.joint_ref_rad, moved, atol=1e-6)
    assert np.all(cmd.walk_goal == 0)


def test_arm_refuses_non_finite_measurement() -> None:
    from xbg.spec.errors import DataError

    gate = SafetyGate(SPEC, CFG)
    with pytest.raises(DataError, match="non-finite"):
        gate.arm(np.full(21, np.nan))


def test_unknown_protection_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown protections"):
        GateConfig(protections=frozenset({"finite", "seatbelt"}))


def _walk_sender(config: GateConfig) -> tuple[SafetyGate, Callable[[float, int], np.ndarray]]:
    """An armed gate past its arming tick, and ``send(value, tick)`` -> the walking goal sent
    for a proposal of ``value`` on the forward axis (joints held at home)."""
    q0 = home_rad()
    gate = SafetyGate(SPEC, config)
    gate.arm(q0)
    gate.step(now_s=0.0, proposal=np.concatenate([q0, np.zeros(3)]))

    def send(value: float, tick: int) -> np.ndarray:
        cmd = gate.step(now_s=tick * DT, proposal=np.concatenate([q0, [value, 0.0, 0.0]]))
        assert cmd is not None
        return cmd.walk_goal

    return gate, send


def test_walk_starts_on_any_value_past_the_deadband_as_in_the_paper() -> None:
    _, send = _walk_sender(GateConfig())
    assert np.all(send(0.15, 1) == 0), "a value under the dead-band started the walk"
    assert send(0.25, 2)[0] > 0, "the gate should start on any value past the dead-band"


def test_walk_deadband_on_the_command_passes_small_turns_of_a_walking_robot_only() -> None:
    """``walk_deadband_on="value"`` (the paper) zeroes each small value, so a walking robot
    never turns by 0.1; "command" passes it while forward is past the dead-band, and still
    zeroes a command whose every value is small."""
    q0 = home_rad()
    sent = {}
    for mode in ("value", "command"):
        gate = SafetyGate(SPEC, GateConfig(walk_deadband_on=mode))
        gate.arm(q0)
        walks = [gate.step(now_s=k * DT, proposal=np.concatenate([q0, w])).walk_goal
                 for k, w in enumerate([[0.0, 0.0, 0.0]] + [[0.6, 0.1, -0.05]] * 30 + [[0.1, 0.1, 0.0]] * 30)]  # fmt: skip
        sent[mode] = np.stack(walks)
    assert np.all(sent["value"][1:31, 1:] == 0) and sent["value"][30, 0] == pytest.approx(0.6)
    assert sent["command"][30] == pytest.approx([0.6, 0.1, -0.05])
    assert np.all(sent["command"][-1] == 0) and np.all(sent["value"][-1] == 0), "all-small commands must stop"
    with pytest.raises(ValueError, match="walk_deadband_on"):
        GateConfig(walk_deadband_on="norm")
