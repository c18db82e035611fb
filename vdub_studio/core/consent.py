"""Consent records: who agreed that their face may be altered, under which agreement.

A dubbing house alters a performer's face only with that performer's
consent. The project keeps one :class:`ConsentRecord` per performer whose
face is altered (``Project.consent``); every export carries the records in
its content credentials (``docs/provenance.md``), and the pre-flight panel,
``vdub-studio dub`` and ``vdub-studio render`` warn when there is none.

A record holds references, not the agreement itself: the performer's name or
role, a reference to the signed agreement (a contract number, a document
management id, a URL), who recorded the consent in the project and when.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import asdict, dataclass
from typing import Any

#: Longest text accepted in a record field (a reference, not a document).
MAX_FIELD = 500
#: Fields of a record, in the order they are shown and saved.
FIELDS = ("performer", "agreement", "recorded_by", "recorded_at")


def now_utc() -> str:
    """The current time as ISO 8601 UTC with seconds (``2026-12-18T07:45:00Z``)."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).strftime("%Y-%m-%dT%H:%M:%SZ")


def _parse_time(text: str) -> _dt.datetime:
    return _dt.datetime.fromisoformat(text.replace("Z", "+00:00") if text.endswith("Z") else text)


@dataclass(frozen=True)
class ConsentRecord:
    """One performer's consent to the alteration of their face.

    Parameters
    ----------
    performer : str
        The performer's name, or their role when the name is confidential.
    agreement : str
        A reference to the signed agreement (contract number, document id, URL).
    recorded_by : str
        Who entered the consent into the project.
    recorded_at : str
        When, as ISO 8601 (a date, or a date and time; UTC recommended).

    Examples
    --------
    >>> r = ConsentRecord("Jane Doe (Anna)", "CT-2026-0142", "M. Editor", "2026-12-18T07:45:00Z")
    >>> ConsentRecord.from_dict(r.to_dict()) == r
    True
    >>> ConsentRecord("", "CT-1", "me", "2026-12-18").problems()
    ['performer is empty']
    """

    performer: str
    agreement: str
    recorded_by: str
    recorded_at: str

    def problems(self) -> list[str]:
        """One sentence per unusable field (empty when the record is complete)."""
        out = []
        for name in FIELDS:
            v = getattr(self, name)
            if not isinstance(v, str):
                out.append(f"{name} must be text, got {type(v).__name__}")
            elif not v.strip():
                out.append(f"{name} is empty")
            elif len(v) > MAX_FIELD:
                out.append(f"{name} is longer than {MAX_FIELD} characters")
        if isinstance(self.recorded_at, str) and self.recorded_at.strip():
            try:
                _parse_time(self.recorded_at.strip())
            except ValueError:
                out.append(f"recorded_at must be an ISO 8601 date or time (2026-12-18 or 2026-12-18T09:30:00Z), "
                           f"got {self.recorded_at!r}")
        return out

    def validated(self) -> "ConsentRecord":
        """``self`` with its fields stripped, or ``ValueError`` naming every unusable field."""
        problems = self.problems()
        if problems:
            raise ValueError("; ".join(problems))
        return ConsentRecord(*(getattr(self, n).strip() for n in FIELDS))

    def to_dict(self) -> dict[str, str]:
        """The saved form (also the ``consent`` entry of a content credential)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Any) -> "ConsentRecord":
        """Read a saved record (``ValueError`` on a missing or bad field)."""
        if not isinstance(d, dict):
            raise ValueError(f"a consent record must be an object, got {type(d).__name__}")
        missing = [n for n in FIELDS if n not in d]
        if missing:
            raise ValueError(f"a consent record lacks {', '.join(missing)}")
        return cls(*(d[n] for n in FIELDS)).validated()

    def summary(self) -> str:
        """One line for lists: ``performer - agreement (recorded by WHO, WHEN)``."""
        return f"{self.performer} - {self.agreement} (recorded by {self.recorded_by}, {self.recorded_at})"


def consent_warning(records: tuple[ConsentRecord, ...] | list[ConsentRecord]) -> str | None:
    """The sentence to show when a project has no consent record (None when it has one).

    Examples
    --------
    >>> consent_warning([]) is not None
    True
    """
    if records:
        return None
    return ("the project holds no consent record of the performer whose face is altered; record it with "
            "`vdub-studio consent PROJECT --add --performer NAME --agreement REF --recorded-by WHO` "
            "or in the editor (File > Consent records)")
