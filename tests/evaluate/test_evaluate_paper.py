"""The paper's Table I layout: measured rows beside the published ones."""

from __future__ import annotations

from xbg.evaluate.paper import PAPER_ABLATION_10, PAPER_RGBD_30, ablation_table, format_table
from xbg.spec.behaviours import INTERACTIVE


def test_paper_numbers_are_the_published_ones() -> None:
    assert [PAPER_ABLATION_10["rgb"][b] for b in INTERACTIVE] == [1.0, 0.3, 1.0, 0.8, 0.4]
    assert set(PAPER_ABLATION_10["depth"].values()) == {0.0}
    assert [PAPER_ABLATION_10["rgbd"][b] for b in INTERACTIVE] == [1.0, 0.6, 0.9, 1.0, 1.0]
    assert [PAPER_RGBD_30[b] for b in INTERACTIVE] == [1.0, 0.53, 1.0, 0.93, 0.9]


def test_ablation_table_puts_measured_beside_paper() -> None:
    measured = {"rgb": {b: {"rate": 0.25} for b in INTERACTIVE}, "rgbd": {"handwave": {"rate": 1.0}}}
    table = ablation_table(measured, trials=10)
    labels = [r["label"] for r in table["rows"]]
    assert labels == [
        "RGB (sim, 10 trials)", "RGB (paper, 10 trials)", "Depth (paper, 10 trials)",
        "RGB-D (sim, 10 trials)", "RGB-D (paper, 10 trials)", "RGB-D (paper, 30 trials)",
    ]  # fmt: skip
    text = format_table(table)
    assert text.splitlines()[2].count("25 %") == 5
    assert "n/a" in text.splitlines()[5]  # rgbd measured only on handwave
