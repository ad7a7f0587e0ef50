"""The report renders from hand-made results: JSON contents, HTML self-contained."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from xbg.evaluate.report import build_report, write_report
from xbg.evaluate.trial import TrialResult


def _trial(behaviour: str, seed: int, reason: str, rt: float | None = None, frames: int = 0, detail: str = "") -> TrialResult:
    rng = np.random.default_rng(seed)
    return TrialResult(
        behaviour=behaviour, seed=seed, success=reason == "success", reason=reason,
        response_time_s=rt, duration_s=10.0, policy="hand-made", detail=detail,
        frames=tuple(rng.integers(0, 255, (8, 8, 3), dtype=np.uint8) for _ in range(frames)),
    )  # fmt: skip


@pytest.fixture
def trials() -> list[TrialResult]:
    return [
        _trial("handwave", 1, "success", 1.0, frames=3),
        _trial("handwave", 2, "success", 2.0),
        _trial("handwave", 3, "no_response", frames=3),
        _trial("handshake", 4, "incomplete", detail="within 5 cm for 0.4 s at most (needs 1 s)"),
        _trial("handshake", 5, "wrong_behaviour"),
        _trial("idle", 6, "success"),
        _trial("passerby", 7, "false_trigger", frames=2),
    ]


def test_report_json_contents(trials: list[TrialResult]) -> None:
    report = build_report(trials, policy="hand-made", config={"trials": 3})
    wave = report["behaviours"]["handwave"]
    assert (wave["successes"], wave["trials"]) == (2, 3)
    assert wave["rate"] == pytest.approx(2 / 3)
    assert wave["failures"] == {"no_response": 1}
    assert wave["response_time_s"]["median"] == 1.5
    assert report["behaviours"]["handshake"]["failures"] == {"incomplete": 1, "wrong_behaviour": 1}
    assert report["mean_rate"] == pytest.approx((2 / 3 + 0.0) / 2)
    ft = report["false_trigger_rate"]
    assert (ft["false_triggers"], ft["trials"], ft["rate"]) == (1, 2, 0.5)
    assert len(report["trials"]) == len(trials)
    assert report["code_version"].startswith("xbg ")


def test_report_writes_and_renders(tmp_path: Path, trials: list[TrialResult]) -> None:
    row = {"behaviour": "walk", "success": False, "reason": "no_response", "response_time_s": None,
           "detail": "never walked forward after the person set off at 6.0 s", "start_s": 0.0, "cue_s": 4.25, "arms_from_rest_rad": 0.853, "walking_fraction": 0.0}
    blending = {"completed": 2, "total": 3, "fraction": 2 / 3, "wilson95": [0.2, 0.9], "sequence": [row]}
    ablation = {"behaviours": ["handwave", "handshake"],
                "rows": [{"label": "RGB-D (measured)", "rates": {"handwave": 1.0, "handshake": 0.5}},
                         {"label": "RGB-D (paper)", "rates": {"handwave": 1.0, "handshake": 0.6}}]}  # fmt: skip
    report = build_report(trials, policy="hand-made <x>", checkpoints=["ck/epoch_3"], blending=blending, ablation=ablation)
    json_path, html_path = write_report(tmp_path, report, trials)
    assert json.loads(json_path.read_text()) == json.loads(json.dumps(report))
    page = html_path.read_text()
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert "hand-made &lt;x&gt;" in page  # escaped
    assert "<svg" in page and page.count("<rect") == len(report["behaviours"])
    # One success and one failure strip for handwave, one failure strip for passerby.
    assert page.count('src="data:image/png;base64,') == 3
    assert "2 of 3 chained interactions" in page and "RGB-D (paper)" in page
    assert "<td>walk</td><td>no_response</td><td>4.2</td><td>0.85</td><td>0 %</td><td>never walked forward" in page
    assert "<td>within 5 cm for 0.4 s at most (needs 1 s)</td><td>-</td></tr>" in page  # the trial's why, in its row
    # A trial recorded for Rerun is linked from its row, relative to the page.
    write_report(tmp_path, {**report, "recordings": {"3": "trial_3.rrd"}}, trials)
    assert ('<td>within 5 cm for 0.4 s at most (needs 1 s)</td><td><a href="trial_3.rrd">trial_3.rrd</a></td></tr>'
            in html_path.read_text())
    assert json.loads(json_path.read_text())["trials"][3]["detail"] == "within 5 cm for 0.4 s at most (needs 1 s)"
    # Offline: nothing is fetched from anywhere.
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert not list(tmp_path.glob(".*.tmp"))
