"""Metric sinks of a run: ``metrics.csv`` (one row per epoch, rewritten atomically) and
TensorBoard event files (per-step training loss, per-epoch validation losses)."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from xbg.dataset.atomic import write_bytes_atomic


class MetricsLog:
    """Collects epoch rows in ``history`` (restored on resume) and mirrors them to disk."""

    def __init__(self, run_dir: Path, *, tensorboard: bool, history: list[dict[str, Any]] | None = None) -> None:
        self.path = Path(run_dir) / "metrics.csv"
        self.history: list[dict[str, Any]] = list(history or [])
        self._writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(str(Path(run_dir) / "tensorboard"))

    def step(self, global_step: int, *, loss: float, samples_per_s: float) -> None:
        if self._writer is not None:
            self._writer.add_scalar("train/loss_step", loss, global_step)
            self._writer.add_scalar("train/samples_per_s", samples_per_s, global_step)

    def epoch(self, row: dict[str, Any]) -> None:
        self.history.append(row)
        columns = list(dict.fromkeys(k for r in self.history for k in r))
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=columns)
        writer.writeheader()
        writer.writerows(self.history)
        write_bytes_atomic(self.path, buffer.getvalue().encode())
        if self._writer is not None:
            for key, value in row.items():
                if key not in ("epoch", "global_step") and isinstance(value, int | float):
                    self._writer.add_scalar(f"epoch/{key}", value, row["epoch"])
            self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
