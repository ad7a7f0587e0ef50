"""``ingest`` a log directory: every selection becomes an episode or a named rejection."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from xbg.dataset.atomic import write_json_atomic
from xbg.dataset.writer import create_dataset
from xbg.ingest.blf_reader import find_recordings
from xbg.ingest.convert import IngestConfig, ingest_selection
from xbg.ingest.records import RecordSelection
from xbg.spec.errors import DataError
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING


@dataclass(kw_only=True)
class IngestResult:
    written: dict[str, dict[str, object]] = field(default_factory=dict)
    rejected: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.rejected


def ingest(
    log_dir: Path,
    out_root: Path,
    *,
    spec: RobotSpec,
    selections: list[RecordSelection] | None = None,
    image_size: int = TIMING.image_size,
    config: IngestConfig | None = None,
    behaviour: str | None = None,
    on_episode: Callable[[str, str], None] | None = None,
) -> IngestResult:
    """Ingest ``selections`` (default: every recording under ``log_dir``, whole, labelled
    ``behaviour``) into ``out_root``.

    A bad selection never stops the others: it is recorded in ``rejected`` with the reason.
    ``ingest_report.json`` in ``out_root`` lists both.
    """
    config = config or IngestConfig()
    log_dir = Path(log_dir)
    if selections is None:
        recordings = find_recordings(log_dir)
        log_dir = recordings[0].parent
        selections = [RecordSelection(name=p.name, behaviour=behaviour) for p in recordings]
    create_dataset(out_root, spec, image_size=image_size)
    result = IngestResult()
    for sel in selections:
        try:
            result.written[sel.episode_id] = ingest_selection(sel, log_dir, Path(out_root), spec, image_size, config)
            status = "ok"
        except DataError as exc:
            result.rejected[sel.episode_id] = str(exc)
            status = f"REJECTED: {exc}"
        if on_episode:
            on_episode(sel.episode_id, status)
    write_json_atomic(
        Path(out_root) / "ingest_report.json",
        {"log_dir": str(log_dir.resolve()), "written": result.written, "rejected": result.rejected},
    )
    return result
