"""``ingest`` a log directory: every selection becomes an episode or a named rejection."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from xbg.dataset.atomic import sha256_file, write_json_atomic
from xbg.dataset.reader import Episode
from xbg.dataset.schema import EPISODES_DIR
from xbg.dataset.writer import create_dataset
from xbg.ingest.blf_reader import find_recordings
from xbg.ingest.convert import IngestConfig, ingest_selection
from xbg.ingest.records import RecordSelection
from xbg.spec.errors import DataError
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING


@dataclass(kw_only=True)
class IngestResult:
    """``written``: new episodes with their sync reports; ``kept``: episodes an earlier run
    already ingested from the same recording, selection and label (their sync reports);
    ``rejected``: episode id -> why."""

    written: dict[str, dict[str, object]] = field(default_factory=dict)
    kept: dict[str, dict[str, object]] = field(default_factory=dict)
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

    A bad selection never stops the others: it is recorded in ``rejected`` with the reason, as
    is an operating-system error while writing it (a full disk: the writer leaves nothing).
    An episode already in ``out_root`` is kept when it was ingested from this very recording
    (its ``.mat`` file unchanged), selection and label, so a rerun resumes; one of the same id
    from anything else is rejected. ``ingest_report.json`` in ``out_root`` lists all three.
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
        existing = Path(out_root) / EPISODES_DIR / sel.episode_id
        try:
            if existing.exists():
                result.kept[sel.episode_id] = _kept_report(existing, sel, log_dir)
                status = "kept (already ingested from this recording)"
            else:
                result.written[sel.episode_id] = ingest_selection(sel, log_dir, Path(out_root), spec, image_size, config)
                status = "ok"
        except DataError as exc:
            result.rejected[sel.episode_id] = str(exc)
            status = f"REJECTED: {exc}"
        except OSError as exc:  # a full disk, a read-only destination: this episode is lost, not the run
            result.rejected[sel.episode_id] = nothing_written(exc)
            status = f"REJECTED: {result.rejected[sel.episode_id]}"
        if on_episode:
            on_episode(sel.episode_id, status)
    write_json_atomic(
        Path(out_root) / "ingest_report.json",
        {"log_dir": str(log_dir.resolve()), "written": result.written, "kept": result.kept, "rejected": result.rejected},
    )
    return result


def nothing_written(exc: OSError) -> str:
    """Why an episode was rejected on an operating-system error while writing it (the writer
    leaves nothing of it): the file, if known, and the error."""
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc} (nothing of it written)"


def _kept_report(path: Path, sel: RecordSelection, log_dir: Path) -> dict[str, object]:
    """The sync report of the episode at ``path`` when it holds ``sel`` of the recording in
    ``log_dir`` as it is now; raises DataError when it holds anything else."""
    meta = Episode(path).meta
    source = meta.get("source") or {}
    mat = Path(str(source.get("mat_file", "")))
    same = (source.get("selection") == sel.episode_id and meta.get("behaviour") == (sel.behaviour or "unknown")
            and mat.parent == (Path(log_dir) / sel.name).resolve() and mat.is_file()
            and sha256_file(mat) == source.get("mat_sha256"))  # fmt: skip
    if not same:
        raise DataError(f"an episode {sel.episode_id} is already there, ingested from {source.get('mat_file')} "
                        f"({source.get('selection')}, {meta.get('behaviour')}), not from this recording and "
                        "selection: ingest into another directory or delete it", source=str(path))  # fmt: skip
    return dict(meta.get("sync_report") or {})
