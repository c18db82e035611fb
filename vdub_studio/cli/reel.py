"""``vdub-studio reel ...``: make a reel, list it, choose faces, analyse and render its shots on Ray (docs/reels.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vdub_studio.core.errors import VdubError

_STATUSES = ("pending", "analysed", "needs review", "approved", "skipped")


def add_parsers(sub) -> None:
    """Add ``reel`` and its actions to the command's subparsers."""
    r = sub.add_parser("reel", help="work on a reel: one picture, its dub stem, the takes, a shot list")
    rs = r.add_subparsers(dest="reel_command", metavar="ACTION", parser_class=type(r))

    n = rs.add_parser("new", help="make a reel folder: shots from --timeline or the cuts, takes placed on the stem")
    n.add_argument("reel", type=Path, metavar="REEL.vdubreel")
    n.add_argument("--picture", type=Path, required=True, help="the reel's picture (video)")
    n.add_argument("--timeline", type=Path, metavar="FILE",
                   help="the editorial timeline (.otio, or CMX 3600 .edl); without it shots come from cut detection")
    n.add_argument("--dub-audio", type=Path, required=True, metavar="STEM",
                   help="the dub stem conformed to the picture (never moved)")
    n.add_argument("--takes", type=Path, nargs="*", default=[], metavar="FILE",
                   help="the dubber's takes; each is placed on the stem by its own audio")
    n.add_argument("--overwrite", action="store_true", help="replace an existing reel of that name")
    n.add_argument("--quiet", action="store_true", help="no progress bars")

    i = rs.add_parser("info", help="list the reel's takes and shots (status, take, chosen face)")
    i.add_argument("reel", type=Path)
    i.add_argument("--json", action="store_true", help="print one JSON object")

    f = rs.add_parser("set-face", help="choose which face of a shot is dubbed")
    f.add_argument("reel", type=Path)
    f.add_argument("shot", help="the shot's name (shot_01...)")
    f.add_argument("face", metavar="N|X,Y|auto",
                   help="N counts from 0 from the left, X,Y is a pixel on the face, auto chooses again")

    s = rs.add_parser("set", help="set a shot's status or notes")
    s.add_argument("reel", type=Path)
    s.add_argument("shot")
    s.add_argument("--status", choices=_STATUSES)
    s.add_argument("--notes", help="the editor's notes (replaces the old ones)")

    a = rs.add_parser("analyse", help="analyse the reel's shots in parallel on Ray")
    a.add_argument("reel", type=Path)
    a.add_argument("--workers", type=int, default=2, help="parallel shots of the local Ray runtime (default 2; 0: "
                                                          "one after another in this process, without Ray)")
    a.add_argument("--address", metavar="ADDR", help="join this Ray cluster instead of starting one (its nodes must "
                                                     "see the reel and its media at the same paths)")
    a.add_argument("--shots", nargs="*", metavar="SHOT", help="only these shots")
    a.add_argument("--quiet", action="store_true")

    d = rs.add_parser("render", help="render the analysed shots in parallel on Ray into the reel's renders/ folder")
    d.add_argument("reel", type=Path)
    d.add_argument("-o", "--output", type=Path,
                   help="also write the whole reel as one file: the picture with the rendered shots in, the stem, "
                        "the timecode (.mov for ProRes/DNxHR, .mp4 for H.264; docs/reels.md, Delivery)")
    d.add_argument("--codec", choices=("prores_hq", "dnxhr_hqx", "mp4"), default="prores_hq",
                   help="codec of the -o file (default prores_hq); untouched frames are copied where it allows")
    d.add_argument("--otio", type=Path, metavar="FILE",
                   help="with -o: the timeline for the NLE (.otio, or a CMX 3600 .edl)")
    d.add_argument("--overwrite", action="store_true", help="replace -o and --otio if they exist")
    d.add_argument("--format", choices=("png", "prores", "mp4"), default="png",
                   help="format of each shot's render (default png: lossless frames)")
    d.add_argument("--workers", type=int, default=2)
    d.add_argument("--address", metavar="ADDR")
    d.add_argument("--shots", nargs="*", metavar="SHOT")
    d.add_argument("--no-provenance", action="store_true", help="do not sign the shot renders")
    d.add_argument("--quiet", action="store_true")

    q = rs.add_parser("report", help="write the reel's QC report: one self-contained HTML file")
    q.add_argument("reel", type=Path)
    q.add_argument("-o", "--output", type=Path, required=True, help="the .html file to write")
    q.add_argument("--quality", action="store_true",
                   help="also re-track every rendered shot for its closure hit rate, opening correlation and flicker "
                        "(about as long as rendering it)")
    q.add_argument("--overwrite", action="store_true", help="replace the report if it exists")
    q.add_argument("--quiet", action="store_true")


class _Board:
    """The terminal's view of a reel run: one bar for the reel, the running shots beside it, a line per shot done."""

    def __init__(self, label: str, total: int, quiet: bool) -> None:
        self.quiet, self.running = quiet, {}
        self.bar = None
        if not quiet and total:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="shot", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{desc}: {n_fmt}/{total_fmt} shots|{bar}| {elapsed} {postfix}")

    def __call__(self, event) -> None:
        if event.shot is None:
            return
        if event.kind == "progress":
            self.running[event.shot] = f"{event.shot} {event.fraction:4.0%} {event.message}"[:48]
        elif event.kind in ("done", "failed", "kept"):
            self.running.pop(event.shot, None)
            o = event.outcome
            line = (f"{event.shot}: kept (its results are valid)" if event.kind == "kept" else
                    f"{event.shot}: {o.status.value}" + (f" ({event.message})" if not o.ok else "") +
                    f" in {o.seconds:.1f} s")
            self._say(line)
            if self.bar is not None and event.kind != "kept":
                self.bar.update(1)
        if self.bar is not None:
            self.bar.set_postfix_str(" | ".join(self.running.values()), refresh=False)

    def _say(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        elif not self.quiet:
            print(line, file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _workers(n: int, address: str | None = None) -> int:
    from vdub_studio.pipeline.reel_batch import local_workers

    if not 0 <= n <= 256:
        raise VdubError(f"--workers must be between 0 and 256, got {n}")
    n, note = local_workers(n, address)
    if note:
        _warn(note)
    return n


def _check_shots(reel, names) -> list[str] | None:
    if names is None:
        return None
    known = {s.name for s in reel.shots}
    for n in names:
        if n not in known:
            raise VdubError(f"the reel has no shot {n!r} (it has {', '.join(sorted(known))})")
    return list(names)


def cmd_reel(args: argparse.Namespace) -> int:
    """Run ``vdub-studio reel ACTION``."""
    action = getattr(args, "reel_command", None)
    if action is None:
        raise VdubError("say what to do with the reel: new, info, set-face, set, analyse, render or report "
                        "(see `vdub-studio reel --help`)")
    return {"new": _new, "info": _info, "set-face": _set_face, "set": _set, "analyse": _analyse,
            "render": _render, "report": _report}[action](args)


def _warn(message: str) -> None:
    print(f"vdub-studio: warning: {message}", file=sys.stderr)


def _new(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.pipeline.reel import new_reel

    reel = new_reel(args.reel, picture=args.picture, stem=args.dub_audio, takes=list(args.takes),
                    timeline=args.timeline, overwrite=args.overwrite,
                    step=lambda label: progress_bar(label, quiet=args.quiet), warn=_warn)
    _print_shots(reel)
    print(f"wrote {reel.folder} ({len(reel.shots)} shots, {sum(t.placed for t in reel.takes)} of "
          f"{len(reel.takes)} takes placed)")
    return 0


def _face_text(face) -> str:
    if face is None or face == "largest":
        return "largest"
    return str(face) if isinstance(face, int) else ",".join(f"{v:g}" for v in face)


def _print_shots(reel) -> None:
    for s in reel.shots:
        face = _face_text(s.face)
        extra = f" ({s.skip_reason})" if s.skip_reason else ""
        extra += f" error: {s.error}" if s.error else ""
        score = "" if s.face_score is None else f" (mouth follows the dialogue: {s.face_score:.2f})"
        print(f"{s.name}  frames {s.start}-{s.stop - 1}  {s.record_in}  {s.status.value}{extra}  "
              f"take {s.take or 'none'}  face {face}{score}")


def _info(args) -> int:
    from vdub_studio.pipeline.reel import load_reel, reel_summary

    summary = reel_summary(load_reel(args.reel))
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    for key in ("reel", "picture", "stem", "fps", "frames", "start_timecode", "stem_start_s", "shots_by_status"):
        print(f"{key}: {summary[key]}")
    print("takes:")
    for t in summary["takes"]:
        where = (f"at sample {t['offset_samples']} ({t['start_s']:.3f} s), confidence {t['confidence']:.2f}"
                 if t["placed"] else "not placed")
        print(f"  {t['name']}: {where}" + (f"; matches no shot: {t['matches_no_shot']}" if "matches_no_shot" in t
                                           else ""))
    print("shots:")
    for s in summary["shots"]:
        face = _face_text(s["face"])
        line = (f"  {s['name']}: frames {s['frames'][0]}-{s['frames'][1] - 1}, {s['record_in']}, {s['status']}, "
                f"take {s['take']}, face {face} ({s['face_chosen']})")
        for key in ("skip_reason", "error", "notes"):
            if key in s:
                line += f"; {key.replace('_', ' ')}: {s[key]}"
        print(line)
    return 0


def _set_face(args) -> int:
    from vdub_studio.cli.faces import parse_face
    from vdub_studio.pipeline.reel import load_reel, set_face

    reel = load_reel(args.reel)
    face = "auto" if args.face.strip().lower() == "auto" else parse_face(args.face)
    try:
        reel.shot(args.shot)
    except KeyError as exc:
        raise VdubError(str(exc.args[0])) from None
    shot = set_face(reel, args.shot, face)
    print(f"{shot.name}: face {_face_text(shot.face)} "
          f"({'automatic' if shot.face_auto else 'chosen by the editor'}); status {shot.status.value}")
    return 0


def _set(args) -> int:
    from vdub_studio.pipeline.reel import load_reel

    reel = load_reel(args.reel)
    try:
        reel.shot(args.shot)
    except KeyError as exc:
        raise VdubError(str(exc.args[0])) from None
    changes = {}
    if args.status is not None:
        changes["status"] = args.status
        changes["skip_reason"] = "skipped by the editor" if args.status == "skipped" else ""
    if args.notes is not None:
        changes["notes"] = args.notes
    if not changes:
        raise VdubError("say what to set: --status or --notes")
    shot = reel.update_shot(args.shot, **changes)
    reel.save()
    print(f"{shot.name}: {shot.status.value}" + (f"; notes: {shot.notes}" if shot.notes else ""))
    return 0


def _analyse(args) -> int:
    from vdub_studio.pipeline.reel import load_reel
    from vdub_studio.pipeline.reel_batch import analyse_reel, analysis_jobs

    workers = _workers(args.workers, args.address)
    reel = load_reel(args.reel)
    shots = _check_shots(reel, args.shots)
    jobs, kept = analysis_jobs(reel, shots)
    board = _Board("analysing", len(jobs), args.quiet)
    try:
        summary = analyse_reel(reel, workers=workers, address=args.address, shots=shots, on_event=board)
    finally:
        board.close()
    _print_shots(reel)
    print(f"analysed {len(summary.ran) - len(summary.failed)} of {len(summary.ran)} shots in {summary.seconds:.1f} s"
          + (f"; {len(summary.kept)} already analysed" if summary.kept else "")
          + (f"; failed: {', '.join(summary.failed)}" if summary.failed else ""))
    return 1 if summary.failed else 0


def _render(args) -> int:
    from vdub_studio.cli.provenance import say_provenance
    from vdub_studio.pipeline.reel import load_reel
    from vdub_studio.pipeline.reel_batch import render_jobs, render_path, render_reel

    if args.otio is not None and args.output is None:
        raise VdubError("--otio goes with -o: the timeline describes the reel file that -o writes")
    workers = _workers(args.workers, args.address)
    reel = load_reel(args.reel)
    if args.output is not None:   # refused before any shot is rendered
        _check_delivery(reel, args)
    shots = _check_shots(reel, args.shots)
    jobs = render_jobs(reel, fmt=args.format, provenance=not args.no_provenance, shots=shots)
    if not jobs:
        raise VdubError(f"no shot of {reel.name} is analysed yet: run `vdub-studio reel analyse {args.reel}` first")
    board = _Board("rendering", len(jobs), args.quiet)
    try:
        summary = render_reel(reel, fmt=args.format, workers=workers, address=args.address,
                              provenance=not args.no_provenance, shots=shots, on_event=board)
    finally:
        board.close()
    for name, o in summary.outcomes.items():
        if o.ok:
            print(f"wrote {render_path(reel, name, args.format)} ({o.frames} frames)")
    if summary.failed:
        print(f"failed: {', '.join(summary.failed)}", file=sys.stderr)
    say_provenance(not args.no_provenance, _warn)
    if args.output is not None:
        _deliver(load_reel(args.reel), args)
    return 1 if summary.failed else 0


def _check_delivery(reel, args) -> None:
    """Refuse, before any work, a reel file or timeline that cannot be written (one sentence)."""
    from vdub_studio.core.safety import Output, check_outputs
    from vdub_studio.media.conform import codec_spec
    from vdub_studio.pipeline.reel_timeline import EDL_SUFFIXES, OTIO_SUFFIXES

    outs = [Output(args.output, "-o", suffixes=codec_spec(args.codec).suffixes)]
    if args.otio is not None:
        outs.append(Output(args.otio, "--otio", suffixes=OTIO_SUFFIXES + EDL_SUFFIXES))
    check_outputs(outs, inputs=[("picture", reel.picture_path()), ("dub stem", reel.stem_path())],
                  projects=[reel.folder], overwrite=args.overwrite)


def _deliver(reel, args) -> None:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.pipeline.handoff import deliver, shot_cuts

    shots = shot_cuts(reel, fmt=args.format)
    with progress_bar("writing the reel", quiet=args.quiet) as prog:
        done = deliver(reel.picture_path(), shots, reel.stem_path(), args.output, codec=args.codec, otio=args.otio,
                       overwrite=args.overwrite, provenance=not args.no_provenance, progress=prog)
    d = done.delivery
    for note in d.notes:
        _warn(note)
    print(f"wrote {d.output} ({d.frames} frames, {d.copied_frames} copied, {d.encoded_frames} re-encoded; "
          f"stem {d.audio}; timecode {d.timecode or 'none'})")
    if done.timeline is not None:
        print(f"wrote {done.timeline}")


def _report(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.core.safety import Output, check_outputs
    from vdub_studio.pipeline.handoff import shot_cuts
    from vdub_studio.pipeline.reel import load_reel
    from vdub_studio.pipeline.reel_report import write_report

    reel = load_reel(args.reel)
    check_outputs([Output(args.output, "-o", suffixes=(".html", ".htm"))], projects=[reel.folder],
                  inputs=[("picture", reel.picture_path()), ("dub stem", reel.stem_path())], overwrite=args.overwrite)
    with progress_bar("report", quiet=args.quiet) as prog:
        shots = shot_cuts(reel, quality=args.quality, progress=prog.sub(0.0, 0.8, "figures"))
        out = write_report(shots, args.output, picture=reel.picture_path(), title=reel.name,
                           overwrite=args.overwrite, progress=prog.sub(0.8, 1.0, "pages"))
    print(f"wrote {out}")
    return 0
