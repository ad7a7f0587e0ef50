"""Checkpoint selection as in the paper: the epoch with the best closed-loop success.

The paper saved several epochs and reported the best one by success rate, because the
lowest validation loss did not give the best behaviour (§IV-B). Choosing on the same trials
that are reported is optimistic; ``xbg eval`` therefore can select on one set of seeds and
report on a disjoint one, and every candidate's score is kept in the report either way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from xbg.evaluate.report import build_report
from xbg.evaluate.trial import TrialResult

SELECTION_RULE = (
    "highest mean success rate over the interactive behaviours; ties broken by the lower "
    "false-trigger rate on idle/passer-by scenes, then by the later checkpoint in the order given"
)


def candidate_score(trials: Sequence[TrialResult]) -> dict[str, Any]:
    """``{"mean_rate", "false_trigger_rate", "trials"}`` of one candidate's trials."""
    report = build_report(trials, policy="candidate")
    return {
        "mean_rate": report["mean_rate"],
        "false_trigger_rate": report["false_trigger_rate"]["rate"],
        "trials": len(trials),
    }


def select_checkpoint(candidates: Mapping[str, Sequence[TrialResult]], *, seeds_note: str) -> dict[str, Any]:
    """Pick one checkpoint among ``candidates`` (name -> its trials, in the order given).

    Returns ``{"rule", "seeds", "candidates": [{"checkpoint", ...score}], "selected"}``.
    ``seeds_note`` says which seeds the selection trials used (stated in the report).
    """
    if not candidates:
        raise ValueError("no checkpoint to select from")
    scored = [{"checkpoint": name, **candidate_score(trials)} for name, trials in candidates.items()]

    def key(item: tuple[int, dict[str, Any]]) -> tuple[float, float, int]:
        order, s = item
        mean = s["mean_rate"] if s["mean_rate"] is not None else -1.0
        ft = s["false_trigger_rate"] if s["false_trigger_rate"] is not None else 0.0
        return mean, -ft, order

    _, best = max(enumerate(scored), key=key)
    return {"rule": SELECTION_RULE, "seeds": seeds_note, "candidates": scored, "selected": best["checkpoint"]}
