"""Checkpoint selection picks by mean success, then false triggers, then the later epoch."""

from __future__ import annotations

from xbg.evaluate.selection import SELECTION_RULE, select_checkpoint
from xbg.evaluate.trial import TrialResult


def _t(behaviour: str, ok: bool, reason: str = "no_response") -> TrialResult:
    return TrialResult(behaviour=behaviour, seed=0, success=ok, reason="success" if ok else reason,
                       response_time_s=1.0 if ok else None, duration_s=5.0, policy="p")  # fmt: skip


def test_selects_best_mean_then_fewer_false_triggers_then_later() -> None:
    good = [_t("handwave", True), _t("handshake", True), _t("idle", True)]
    good_noisy = [_t("handwave", True), _t("handshake", True), _t("idle", False, "false_trigger")]
    worse = [_t("handwave", True), _t("handshake", False), _t("idle", True)]
    sel = select_checkpoint({"e1": worse, "e2": good_noisy, "e3": good, "e4": list(good)}, seeds_note="s")
    assert sel["selected"] == "e4"  # e3 and e4 tie on everything: the later one
    assert sel["rule"] == SELECTION_RULE
    assert [c["checkpoint"] for c in sel["candidates"]] == ["e1", "e2", "e3", "e4"]
    assert sel["candidates"][0]["mean_rate"] == 0.5
    assert select_checkpoint({"e1": good, "e2": good_noisy}, seeds_note="s")["selected"] == "e1"
