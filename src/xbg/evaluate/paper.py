"""The paper's published success rates (Cardenas-Perez et al., §IV-C, Table I) and the
side-by-side table of measured results in that layout.

These are real-robot numbers with people not in the training data; the simulator's are
not directly comparable, which is why the table labels every row with where it came from.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from xbg.spec.behaviours import INTERACTIVE

PAPER_ABLATION_10: dict[str, dict[str, float]] = {
    "rgb": dict(zip(INTERACTIVE, (1.00, 0.30, 1.00, 0.80, 0.40), strict=True)),
    "depth": dict(zip(INTERACTIVE, (0.0, 0.0, 0.0, 0.0, 0.0), strict=True)),
    "rgbd": dict(zip(INTERACTIVE, (1.00, 0.60, 0.90, 1.00, 1.00), strict=True)),
}
"""Table I: success over 10 trials per behaviour, per exteroceptive input."""

PAPER_RGBD_30: dict[str, float] = dict(zip(INTERACTIVE, (1.00, 0.53, 1.00, 0.93, 0.90), strict=True))
"""RGB-D over 30 trials per behaviour (§IV-C text)."""

PAPER_ORDERING = (("rgbd", "rgb", False), ("rgb", "depth", True), ("rgbd", "depth", True))
"""Table I's ordering, RGB-D >= RGB > Depth, as (higher, lower, strict) pairs."""

PAPER_BLENDING_30 = 0.70
"""Behaviour blending: completed fraction of 30 randomly chained interactions (§IV-D)."""

VARIANT_LABELS = {"rgb": "RGB", "depth": "Depth", "rgbd": "RGB-D"}
_HEADERS = {
    "handwave": "Handwave", "handshake": "Handshake", "payload_reception": "Payload rec.",
    "walk": "Walk", "walk_with_payload": "Walk w/ payload",
}  # fmt: skip


def ablation_table(measured: Mapping[str, Mapping[str, Any]], *, trials: int,
                   networks: Mapping[str, int] | None = None) -> dict[str, Any]:
    """Rows of Table I: for each variant, the measured rates then the paper's.

    ``measured`` maps a variant (``rgb``, ``depth``, ``rgbd``) to its report's
    ``behaviours`` dict, or to the rates pooled over ``networks[variant]`` networks of that
    variant, ``trials`` per behaviour each. Returns ``{"behaviours", "trials", "rows":
    [{"label", "variant", "source", "rates"}]}``, which ``xbg.evaluate.html`` renders.
    """
    rows: list[dict[str, Any]] = []
    for variant in ("rgb", "depth", "rgbd"):
        label = VARIANT_LABELS[variant]
        if variant in measured:
            n = (networks or {}).get(variant, 1)
            where = f"sim, {trials} trials" if n == 1 else f"sim, {n} networks x {trials} trials"
            rates = {b: measured[variant][b]["rate"] for b in INTERACTIVE if b in measured[variant]}
            rows.append({"label": f"{label} ({where})", "variant": variant, "source": "measured", "rates": rates})
        rows.append({"label": f"{label} (paper, 10 trials)", "variant": variant, "source": "paper", "rates": PAPER_ABLATION_10[variant]})
    rows.append({"label": "RGB-D (paper, 30 trials)", "variant": "rgbd", "source": "paper", "rates": PAPER_RGBD_30})
    return {"behaviours": list(INTERACTIVE), "trials": trials, "rows": rows}


def format_table(table: Mapping[str, Any]) -> str:
    """Plain-text rendering of ``ablation_table`` for the console."""
    columns = [_HEADERS.get(b, b) for b in table["behaviours"]]
    label_w = max(len(r["label"]) for r in table["rows"])
    col_w = max(len(c) for c in columns)
    lines = [" " * label_w + " | " + " | ".join(c.rjust(col_w) for c in columns)]
    lines.append("-" * len(lines[0]))
    for row in table["rows"]:
        cells = []
        for b in table["behaviours"]:
            rate = row["rates"].get(b)
            cells.append(("n/a" if rate is None else f"{100 * rate:.0f} %").rjust(col_w))
        lines.append(row["label"].ljust(label_w) + " | " + " | ".join(cells))
    return "\n".join(lines)
