"""Record selection: the reference's ``name@start@end`` syntax (seconds, empty = open)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from xbg.spec.behaviours import behaviour_id
from xbg.spec.errors import DataError


@dataclass(frozen=True, kw_only=True)
class RecordSelection:
    """A time range of one recording; seconds from the recording's first camera frame."""

    name: str
    start_s: float | None = None
    end_s: float | None = None
    behaviour: str | None = None

    @property
    def episode_id(self) -> str:
        if self.start_s is None and self.end_s is None:
            return self.name
        fmt = lambda v: "" if v is None else f"{v:g}"  # noqa: E731
        return f"{self.name}@{fmt(self.start_s)}@{fmt(self.end_s)}"

    @classmethod
    def parse(cls, text: str, *, behaviour: str | None = None) -> RecordSelection:
        """``name``, ``name@start@end`` or ``name@start@end:behaviour``."""
        if ":" in text:
            text, behaviour = text.rsplit(":", 1)
        parts = text.split("@")
        if len(parts) not in (1, 3) or not parts[0]:
            raise DataError(f"record {text!r}: expected 'name' or 'name@start@end' (seconds)")
        try:
            start = float(parts[1]) if len(parts) == 3 and parts[1] else None
            end = float(parts[2]) if len(parts) == 3 and parts[2] else None
        except ValueError:
            raise DataError(f"record {text!r}: start and end must be numbers of seconds") from None
        if start is not None and end is not None and end <= start:
            raise DataError(f"record {text!r}: end must be after start")
        if behaviour is not None:
            try:
                behaviour_id(behaviour)  # validates the name
            except ValueError as exc:
                raise DataError(f"record {text!r}: {exc}") from None
        return cls(name=parts[0], start_s=start, end_s=end, behaviour=behaviour)


def load_records_file(path: Path) -> list[RecordSelection]:
    """A YAML list of ``{record: "name@start@end", behaviour: handwave}`` entries."""
    items = yaml.safe_load(Path(path).read_text()) or []
    if not isinstance(items, list):
        raise DataError("expected a YAML list of {record, behaviour} entries", source=str(path))
    out = []
    for i, item in enumerate(items):
        if isinstance(item, str):
            out.append(RecordSelection.parse(item))
        elif isinstance(item, dict) and "record" in item:
            out.append(RecordSelection.parse(str(item["record"]), behaviour=item.get("behaviour")))
        else:
            raise DataError(f"entry {i}: expected a string or a mapping with 'record'", source=str(path))
    return out
