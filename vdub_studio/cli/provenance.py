"""The ``consent`` and ``provenance`` commands, and the ``--no-provenance`` flag of the exports.

``vdub-studio consent PROJECT`` lists, adds and removes the consent records
of the performers whose face is altered; ``vdub-studio provenance FILE``
prints the content credentials of any file (``docs/provenance.md``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vdub_studio.core.errors import VdubError

NO_PROVENANCE_HELP = ("write the output WITHOUT content credentials (no C2PA manifest saying that the face was "
                      "altered); only for tests and internal previews")


def add_parsers(sub) -> None:
    """Add the ``consent`` and ``provenance`` subcommands to ``sub``."""
    c = sub.add_parser("consent", help="list, add or remove the consent records of the performers whose face is altered")
    c.add_argument("project", type=Path)
    c.add_argument("--add", action="store_true", help="add a record (with --performer, --agreement, --recorded-by)")
    c.add_argument("--performer", help="the performer's name, or their role when the name is confidential")
    c.add_argument("--agreement", help="reference to the signed agreement (contract number, document id, URL)")
    c.add_argument("--recorded-by", help="who records the consent (you)")
    c.add_argument("--date", help="when it was recorded, ISO 8601 (default: now, UTC)")
    c.add_argument("--remove", type=int, metavar="N", help="remove record N (as numbered by the list)")
    c.add_argument("--json", action="store_true", help="print the records as JSON")

    p = sub.add_parser("provenance", help="print the content credentials (C2PA manifest) of a file or PNG sequence")
    p.add_argument("file", type=Path, help="a video or image file (ours or another tool's), or a PNG sequence folder")
    p.add_argument("--json", action="store_true", help="print the whole manifest store and its validation as JSON")


def cmd_consent(args: argparse.Namespace) -> int:
    """List, add or remove consent records, then save the project."""
    from vdub_studio.core.consent import ConsentRecord, now_utc
    from vdub_studio.core.project import Project

    proj = Project.load(args.project, check_media=False)
    if args.add and args.remove is not None:
        raise VdubError("give --add or --remove, not both")
    if args.add:
        missing = [f"--{n.replace('_', '-')}" for n in ("performer", "agreement", "recorded_by") if not getattr(args, n)]
        if missing:
            raise VdubError(f"a consent record needs {', '.join(missing)}")
        try:
            record = ConsentRecord(args.performer, args.agreement, args.recorded_by, args.date or now_utc()).validated()
        except ValueError as exc:
            raise VdubError(f"cannot record the consent: {exc}") from None
        proj.consent = proj.consent + (record,)
        proj.save()
        print(f"recorded consent {len(proj.consent)}: {record.summary()}")
    elif args.remove is not None:
        if not 1 <= args.remove <= len(proj.consent):
            raise VdubError(f"--remove {args.remove}: the project holds {len(proj.consent)} consent record(s), "
                            "numbered from 1")
        record = proj.consent[args.remove - 1]
        proj.consent = proj.consent[:args.remove - 1] + proj.consent[args.remove:]
        proj.save()
        print(f"removed consent record {args.remove}: {record.summary()}")
    elif args.json:
        print(json.dumps([r.to_dict() for r in proj.consent], indent=2))
    elif not proj.consent:
        print("no consent records")
    else:
        for i, r in enumerate(proj.consent, 1):
            print(f"{i}. {r.summary()}")
    return 0


def cmd_provenance(args: argparse.Namespace) -> int:
    """Print the content credentials of a file; exit 1 when they do not match the content."""
    from vdub_studio.pipeline.provenance import describe_report, read_provenance

    report = read_provenance(args.file)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print("\n".join(describe_report(report)))
    return 0 if report.intact else 1


def say_provenance(enabled: bool, warn) -> None:
    """Tell the user how the outputs just written are signed (or that they are not)."""
    if not enabled:
        warn("the output carries NO content credentials (--no-provenance): nothing in it says that the face "
             "was altered")
        return
    from vdub_studio.pipeline.signing import credentials

    print(f"content credentials: {credentials(create=False).describe()}", file=sys.stdout)
