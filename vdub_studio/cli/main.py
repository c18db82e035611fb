"""The ``vdub-studio`` command.

With no arguments it opens the editor. Subcommands run the pipeline from a
terminal, with progress bars on every long step. Any
:class:`~vdub_studio.core.errors.VdubError` is printed as one line on stderr
and gives exit status 2; a cancelled run (Ctrl-C) gives 130 and leaves no
partial output.

Each subcommand imports the layers it runs inside its own function, and only
there: measured on 2026-12-18 (2 cores, load 7), importing this module takes
0.04-0.11 s and ``vdub_studio.pipeline.dub`` another 8.8-12 s (SciPy, numba,
PyAV, pocketsphinx). With the imports at the top, ``--help``, ``--version`` and
every refused input (one sentence, exit 2) would wait for all of that first.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("GLOG_minloglevel", "2")  # silence MediaPipe's C++ log on stderr
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

from vdub_studio import __version__
from vdub_studio.cli.provenance import NO_PROVENANCE_HELP, cmd_consent, cmd_provenance, say_provenance
from vdub_studio.cli.provenance import add_parsers as add_provenance_parsers
from vdub_studio.cli.faces import parse_face as _parse_face
from vdub_studio.cli.reel import add_parsers as add_reel_parsers
from vdub_studio.cli.reel import cmd_reel
from vdub_studio.core.errors import Cancelled, VdubError
from vdub_studio.core.safety import FORMATS


class _VersionAction(argparse.Action):
    """``--version``: the version, the source commit and the model hashes (``pipeline/about.py``)."""

    def __init__(self, option_strings, dest, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from vdub_studio.pipeline.about import version_text

        print(version_text())
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error said in one line like every other error."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"vdub-studio: error: {message} (see `{self.prog} --help`)\n")


class _Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP: stop as Ctrl-C does (clean up, one line), with the signal's exit status."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _stop_on_signals() -> None:
    import signal

    def stop(signum, _frame):
        raise _Stopped(signum)

    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            signal.signal(sig, stop)
        except (ValueError, OSError):  # not the main thread, or not on this platform
            pass


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="vdub-studio", description="Visual dubbing: make an actor speak the dub.")
    p.add_argument("--version", action=_VersionAction, help="print the version, the commit and the model hashes")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    g = sub.add_parser("gui", help="open the editor (the default with no command)")
    g.add_argument("project", nargs="?", type=Path,
                   help="a NAME.vdub project folder to open, or a NAME.vdubreel reel (its Shots dock and first shot)")

    d = sub.add_parser("dub", help="run the whole pipeline on a target shot and a dubber clip (or a dub stem)")
    d.add_argument("target", type=Path, help="the actor's shot (video)")
    d.add_argument("dubber", type=Path, nargs="?",
                   help="the dubber's recording (video with the dubbed voice); without it, --dub-audio alone "
                        "moves the mouth (audio-driven, from the actor's own footage)")
    d.add_argument("--script", type=Path, help="text file with the dubbed script (improves lip events)")
    d.add_argument("--dub-audio", type=Path, metavar="STEM",
                   help="the dub stem, conformed to the picture (sample 0 = the target's first frame, or placed "
                        "by timecode when both carry one); it is never moved, the dubber take is placed in it. "
                        "Without a dubber clip the stem alone moves the mouth (audio-driven)")
    d.add_argument("--target-script", type=Path, metavar="FILE",
                   help="text file with what the actor says in the shot (audio-driven dubs: aligns the actor's "
                        "own phones instead of recognising them)")
    d.add_argument("--language", default="en", metavar="CODE",
                   help="language of the dub (default en). The speech model is US English: for any other "
                        "language the lip events come from the dubber's lips first")
    d.add_argument("-o", "--output", type=Path, required=True,
                   help="output video (.mp4, .mov, or a folder for png, png16, exr)")
    d.add_argument("--project", type=Path, help="project folder to create or reuse (default: OUTPUT.vdub beside it)")
    d.add_argument("--format", choices=FORMATS, help="output format (default: from the extension; prores4444, "
                   "dnxhr (DNxHR HQX), png16 (16-bit PNG sequence) and exr (half-float scene-linear OpenEXR "
                   "sequence) only when asked)")
    d.add_argument("--target-face", metavar="N|X,Y",
                   help="which face to dub when the shot shows several: N counts from 0 from the left, "
                        "X,Y is a pixel on it (default: the face whose mouth follows the shot's own dialogue; "
                        "the largest in a shot without sound)")
    d.add_argument("--dubber-face", metavar="N|X,Y", help="which face of the dubber clip to follow (as --target-face)")
    d.add_argument("--offset", metavar="SECONDS|auto",
                   help="place the dubber clip at SECONDS on the target timeline, or 'auto': where the dub lines "
                        "up with the actor's own speech (refused at low confidence). Default: the take's place "
                        "in the --dub-audio stem, or 0 without a stem. A stem itself is never moved")
    d.add_argument("--cuts", choices=("refuse", "split"), default="refuse",
                   help="a hard cut in the target: refuse the clip (default), or dub its parts as separate shots "
                        "(shot projects in the project folder, one output)")
    d.add_argument("--review", type=Path, metavar="FILE", help="also write a side-by-side review render (.mp4)")
    d.add_argument("--burn-in", action="store_true",
                   help="draw each frame's timecode and frame number on the --review render")
    d.add_argument("--overwrite", action="store_true", help="replace output files that already exist")
    d.add_argument("--no-provenance", action="store_true", help=NO_PROVENANCE_HELP)
    d.add_argument("--quiet", action="store_true", help="no progress bars")

    r = sub.add_parser("render", help="render a project to a video")
    r.add_argument("project", type=Path)
    r.add_argument("-o", "--output", type=Path, required=True)
    r.add_argument("--format", choices=FORMATS)
    r.add_argument("--range", help="frames START:STOP of the target to render (STOP exclusive)")
    r.add_argument("--review", action="store_true", help="side-by-side review render: original | dubber | result")
    r.add_argument("--burn-in", action="store_true",
                   help="draw each frame's SMPTE timecode (the target's own, else from 00:00:00:00) and frame "
                        "number at the foot of each panel; meant for review renders, allowed for any format")
    r.add_argument("--overwrite", action="store_true", help="replace the output if it already exists")
    r.add_argument("--no-provenance", action="store_true", help=NO_PROVENANCE_HELP)
    r.add_argument("--quiet", action="store_true")

    i = sub.add_parser("info", help="print what a project holds")
    i.add_argument("project", type=Path)
    i.add_argument("--json", action="store_true", help="print one JSON object")

    c = sub.add_parser("contact-sheet", help="write a PNG of original/dubber/composite frames around every closure")
    c.add_argument("project", type=Path)
    c.add_argument("-o", "--output", type=Path, required=True, help="the PNG to write")
    c.add_argument("--columns", type=int, default=5, help=f"frames per closure ({_LIMITS['columns'][0]}-"
                   f"{_LIMITS['columns'][1]})")
    c.add_argument("--cell", type=int, default=160, help=f"size of each cell in pixels ({_LIMITS['cell'][0]}-"
                   f"{_LIMITS['cell'][1]})")
    c.add_argument("--max-events", type=int, default=12, help=f"at most this many closures ({_LIMITS['max_events'][0]}-"
                   f"{_LIMITS['max_events'][1]})")
    c.add_argument("--overwrite", action="store_true", help="replace the PNG if it already exists")
    c.add_argument("--quiet", action="store_true")

    e = sub.add_parser("events", help="list a project's lip events, or exchange them with a TextGrid")
    e.add_argument("project", type=Path)
    e.add_argument("--export", type=Path, metavar="FILE", help="write words, phones and events to a TextGrid")
    e.add_argument("--import", dest="import_", type=Path, metavar="FILE",
                   help="replace the project's events with those of a TextGrid's events tier (marked imported)")
    e.add_argument("--overwrite", action="store_true", help="replace the exported TextGrid if it already exists")

    x = sub.add_parser("export-mesh", help="write the actor's blendshape model and the synthesised meshes (.glb/.obj/.ply)")
    x.add_argument("project", type=Path)
    x.add_argument("-o", "--output", type=Path, required=True, help="FILE.glb, FILE.obj or FILE.ply")
    x.add_argument("--frames", metavar="A:B", help="target frames A (included) to B (excluded); all by default")
    x.add_argument("--overwrite", action="store_true", help="replace the output if it already exists")
    x.add_argument("--quiet", action="store_true")

    b = sub.add_parser("bench", help="run a named benchmark and print its figures")
    b.add_argument("name", help="benchmark name (see `vdub-studio bench list`)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--testdata", type=Path, help="test material folder (default: $VDUB_TESTDATA or ../shared/testdata)")
    b.add_argument("--only", metavar="PARTS", help="run only these comma-separated parts of a benchmark that has "
                   "parts (picture: tracking, render, dub); default all")
    b.add_argument("--long", action="store_true",
                   help="also the figures that need a long shot (bench picture: a 10-minute shot, "
                        "about half an hour more)")

    add_provenance_parsers(sub)
    add_reel_parsers(sub)

    m = sub.add_parser("models", help="manage the model files")
    msub = m.add_subparsers(dest="models_command", metavar="ACTION")
    mf = msub.add_parser("fetch", help="obtain and verify the face model (cached per user)")
    mf.add_argument("--force", action="store_true", help="fetch again even if cached")
    mf.add_argument("--quiet", action="store_true")
    msub.add_parser("path", help="print where the face model is")
    return p


#: Bounds of the contact sheet's numbers (a cell of 100,000 px would ask for tens of GB).
_LIMITS = {"columns": (1, 24), "cell": (16, 1024), "max_events": (1, 500)}


def _format_for(output: Path, explicit: str | None) -> str:
    """The video format of ``output``: ``--format``, else from its suffix (an unknown suffix is refused)."""
    from vdub_studio.media import format_for

    return explicit or format_for(output)


def _in_range(name: str, value: int) -> int:
    lo, hi = _LIMITS[name]
    if not lo <= value <= hi:
        raise VdubError(f"--{name.replace('_', '-')} must be between {lo} and {hi}, got {value}")
    return value


def _warn(message: str) -> None:
    print(f"vdub-studio: warning: {message}", file=sys.stderr)


def _cmd_models(args) -> int:
    from vdub_studio.capture.models import face_landmarker_path, fetch_face_landmarker
    from vdub_studio.cli.progress import progress_bar

    if args.models_command == "fetch":
        with progress_bar("face model", quiet=args.quiet) as prog:
            path = fetch_face_landmarker(progress=prog, force=args.force)
        if not args.quiet:
            print(path)
        return 0
    if args.models_command == "path":
        print(face_landmarker_path(fetch=False))
        return 0
    raise VdubError("say what to do with the models: `vdub-studio models fetch` or `vdub-studio models path`")


def _parse_range(text: str | None) -> tuple[int, int | None] | None:
    if not text:
        return None
    import re

    m = re.fullmatch(r"([0-9]*):([0-9]*)", text.strip(), flags=re.ASCII)
    if m is None:
        raise VdubError(f"--range must look like START:STOP (frames), got {text!r}")
    start = int(m.group(1)) if m.group(1) else 0
    stop = int(m.group(2)) if m.group(2) else None
    if start < 0 or (stop is not None and stop <= start):
        raise VdubError(f"--range {text!r} is empty or negative")
    return start, stop


def _cmd_dub(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.core.safety import read_text_input
    from vdub_studio.pipeline.dub import dub

    fmt = _format_for(args.output, args.format)
    script = target_script = None
    if args.dubber is None and args.dub_audio is None:
        raise VdubError("give the dubber clip, or the dub audio alone with --dub-audio (audio-driven dub)")
    if args.script is not None:
        script = read_text_input(args.script, "script file").strip()
    if args.target_script is not None:
        target_script = read_text_input(args.target_script, "target script file").strip()
    faces = {"target_face": _parse_face(args.target_face), "dubber_face": _parse_face(args.dubber_face)}
    from vdub_studio.pipeline.timing import parse_offset_request

    offset = parse_offset_request(args.offset)
    if args.review is not None and args.cuts == "split":
        raise VdubError("--review renders one shot; with --cuts split render a shot's project with `render --review`")
    english = args.language.lower().replace("_", "-").split("-")[0] == "en"
    result = dub(args.target, args.dubber, output=args.output, script=script, dub_audio=args.dub_audio,
                 project_dir=args.project, fmt=fmt, faces=faces, english=english, review=args.review,
                 burn_in=args.burn_in, overwrite=args.overwrite, script_path=args.script, offset=offset, cuts=args.cuts,
                 target_script=target_script, target_script_path=args.target_script,
                 step=lambda label: progress_bar(label, quiet=args.quiet), warn=_warn,
                 provenance=not args.no_provenance)
    if result.shots:
        for shot in result.shots:
            a, b = shot["frames"]
            print(f"shot {shot['name']}: frames {a}-{b - 1} {shot['status']}" +
                  (f" ({shot['reason']})" if shot.get("reason") else ""))
        print(f"wrote {result.output} ({result.frames} frames, {len(result.shots)} shots); "
              f"shot projects in {result.project.folder.parent}")
        say_provenance(not args.no_provenance, _warn)
        return 0
    print(f"wrote {result.output} ({result.frames} frames); project {result.project.folder}")
    if args.review is not None:
        print(f"wrote {args.review}")
    say_provenance(not args.no_provenance, _warn)
    return 0


def _cmd_render(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import check_output_writable, render_project

    fmt = _format_for(args.output, args.format)
    frame_range = _parse_range(args.range)
    proj = Project.load(args.project)
    check_output_writable(args.output, fmt, proj, overwrite=args.overwrite, label="-o")
    from vdub_studio.media import probe
    from vdub_studio.pipeline.dub import size_note

    from vdub_studio.core.consent import consent_warning

    note = size_note(*probe(proj.target_path()).display_size, fmt)
    if note:
        _warn(note)
    with progress_bar("rendering", quiet=args.quiet) as prog:
        n = render_project(proj, args.output, fmt=fmt, frame_range=frame_range, review=args.review, progress=prog,
                           overwrite=args.overwrite, burn_in=args.burn_in, provenance=not args.no_provenance)
    print(f"wrote {args.output} ({n} frames)")
    if consent_warning(proj.consent):
        _warn(consent_warning(proj.consent))
    say_provenance(not args.no_provenance, _warn)
    return 0


def _cmd_info(args) -> int:
    from vdub_studio.pipeline.dub import project_info

    info = project_info(args.project)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for key, value in info.items():
            if isinstance(value, dict):
                print(f"{key}:")
                for k, v in value.items():
                    print(f"  {k}: {v}")
            else:
                print(f"{key}: {value}")
    return 0


def _cmd_contact_sheet(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.core.safety import Output, check_outputs
    from vdub_studio.pipeline.contact import contact_sheet
    from vdub_studio.pipeline.dub import project_inputs
    from vdub_studio.pipeline.session import Session

    columns, cell = _in_range("columns", args.columns), _in_range("cell", args.cell)
    max_events = _in_range("max_events", args.max_events)
    session = Session.open(args.project)
    try:
        check_outputs([Output(args.output, "-o", suffixes=(".png",))], inputs=project_inputs(session.project),
                      projects=[session.project.folder], overwrite=args.overwrite)
        with progress_bar("contact sheet", quiet=args.quiet) as prog:
            out = contact_sheet(session, args.output, columns=columns, cell=cell,
                                max_events=max_events, progress=prog, overwrite=args.overwrite)
    finally:
        session.close()
    print(f"wrote {out}")
    return 0


def _cmd_events(args) -> int:
    from vdub_studio.core.project import Project
    from vdub_studio.core.safety import Output, check_outputs
    from vdub_studio.pipeline.dub import project_inputs
    from vdub_studio.pipeline.textgrids import export_events, import_events

    proj = Project.load(args.project)
    if args.export is not None:
        inputs = project_inputs(proj) + ([("imported TextGrid", args.import_)] if args.import_ is not None else [])
        check_outputs([Output(args.export, "--export", suffixes=(".textgrid",))], inputs=inputs,
                      projects=[proj.folder], overwrite=args.overwrite)
    if args.import_ is not None:
        n = import_events(proj, args.import_, warn=_warn)
        print(f"imported {n} events from {args.import_}")
    if args.export is not None:
        export_events(proj, args.export, overwrite=args.overwrite)
        print(f"wrote {args.export}")
    if args.import_ is None and args.export is None:
        for ev in proj.events:
            print(f"{ev.start:8.3f} {ev.end:8.3f}  {ev.kind.value:<11} {ev.status.value:<9} {ev.source.value:<11} "
                  f"{ev.strength:.2f}  {ev.label}")
    return 0


def _cmd_bench(args) -> int:
    from vdub_studio import bench
    from vdub_studio.cli.progress import progress_bar

    if args.name == "list":
        for name in sorted(bench.BENCHMARKS):
            print(name)
        return 0
    try:
        module = bench.load(args.name)
    except KeyError as exc:
        raise VdubError(str(exc.args[0])) from None
    extra = {}
    if args.long:
        import inspect

        if "long" not in inspect.signature(module.run).parameters:
            raise VdubError(f"benchmark {args.name} has no --long figures")
        extra["long"] = True
    testdata = args.testdata or bench.testdata_dir()
    if not testdata.is_dir():
        raise VdubError(f"test material not found at {testdata} (set VDUB_TESTDATA or pass --testdata)")
    options = {}
    if args.only:
        parts = getattr(module, "PARTS", ())
        only = tuple(p.strip() for p in args.only.split(",") if p.strip())
        bad = [p for p in only if p not in parts]
        if not parts or bad or not only:
            raise VdubError(f"bench {args.name} has no part {', '.join(map(repr, bad)) or repr(args.only)}"
                            + (f" (its parts: {', '.join(parts)})" if parts else " (it has no parts)"))
        options["only"] = only
    with progress_bar(f"bench {args.name}", quiet=args.json) as prog:
        figures = module.run(testdata=testdata, progress=prog, **extra, **options)
    if args.json:
        print(json.dumps(figures, default=float))
    else:
        _print_figures(figures)
    return 0


def _print_figures(figures: dict, indent: str = "") -> None:
    for key, value in figures.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            _print_figures(value, indent + "  ")
        elif isinstance(value, float):
            print(f"{indent}{key}: {value:.4g}")
        else:
            print(f"{indent}{key}: {value}")


def _cmd_export_mesh(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.mesh_export import export_mesh

    try:
        frames = _parse_range(args.frames)
    except VdubError:
        raise VdubError(f"--frames must look like A:B (target frames, A included, B excluded), "
                        f"got {args.frames!r}") from None
    proj = Project.load(args.project)
    with progress_bar("export mesh", quiet=args.quiet) as prog:
        out = export_mesh(proj, args.output, frames=frames, overwrite=args.overwrite, progress=prog)
    print(f"wrote {out}")
    return 0


def _cmd_gui(args) -> int:
    try:
        from vdub_studio.gui.app import main as gui_main
    except ImportError as exc:
        raise VdubError(f"the editor cannot start: {exc}") from None
    return gui_main(getattr(args, "project", None))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vdub-studio`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    _stop_on_signals()
    from vdub_studio.core.memory import keep_large_buffers_mapped

    keep_large_buffers_mapped()   # frame-sized buffers do not pile up in the heap over a long shot
    handlers = {"dub": _cmd_dub, "render": _cmd_render, "info": _cmd_info, "bench": _cmd_bench,
                "models": _cmd_models, "contact-sheet": _cmd_contact_sheet, "events": _cmd_events,
                "export-mesh": _cmd_export_mesh, "gui": _cmd_gui, None: _cmd_gui,
                "consent": cmd_consent, "provenance": cmd_provenance, "reel": cmd_reel}
    try:
        status = handlers[args.command](args)
        sys.stdout.flush()  # a closed pipe is found here, not in the interpreter's exit
        return status
    except VdubError as exc:
        print(f"vdub-studio: error: {exc}", file=sys.stderr)
        return 2
    except _Stopped as exc:
        import signal

        print(f"vdub-studio: stopped by {signal.Signals(exc.signum).name}; nothing was left half-written",
              file=sys.stderr)
        return 128 + exc.signum
    except (Cancelled, KeyboardInterrupt):
        print("vdub-studio: cancelled", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `vdub-studio info P | head`: the reader has what it wanted
        _silence_stdout()
        return 141
    except OSError as exc:  # disk full, read-only folder, name too long: the system's words, the file, the fix
        print(f"vdub-studio: error: {_os_error_sentence(exc, args)}", file=sys.stderr)
        return 2
    except MemoryError:
        print("vdub-studio: error: not enough memory for this job; try a shorter range or smaller sizes",
              file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line for the user, the traceback in a log file for the report
        log = _write_crash_log(argv)
        print(f"vdub-studio: internal error ({type(exc).__name__}: {exc}); details in {log}; please report it",
              file=sys.stderr)
        return 1


#: What to do about the system errors a user can fix.
_OS_FIXES = {
    "ENOSPC": "free some space or write to another disk", "EDQUOT": "free some space or write to another disk",
    "EROFS": "the disk is read-only; choose another folder",
    "EACCES": "choose a folder you may write to", "EPERM": "choose a folder you may write to",
    "ENAMETOOLONG": "choose a shorter name (for dub, or a shorter --project)",
}


def _os_error_sentence(exc: OSError, args) -> str:
    """One sentence for a system error: which file (the output the user named, not our temporary), why, and the fix."""
    import errno

    name = str(exc.filename) if exc.filename else ""
    output = getattr(args, "output", None) or getattr(args, "export", None)
    if output is not None and (not name or ".part" in Path(name).name):
        name = str(output)
    fix = _OS_FIXES.get(errno.errorcode.get(exc.errno or 0, ""), "")
    return f"cannot write {name or 'a file'}: {exc.strerror or exc}" + (f"; {fix}" if fix else "")


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that Python's exit flush does not fail a second time."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _write_crash_log(argv) -> str:
    """Write the current traceback to the user's log folder; return its path (or 'stderr' if that fails)."""
    import time
    import traceback

    try:
        from platformdirs import user_log_dir

        folder = Path(user_log_dir("vdub-studio", appauthor=False))
        folder.mkdir(parents=True, exist_ok=True)
        log = folder / f"crash-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        log.write_text(f"vdub-studio {__version__}\nargv: {argv if argv is not None else sys.argv}\n\n"
                       + traceback.format_exc(), encoding="utf-8")
        return str(log)
    except OSError:
        return "the log folder (it could not be written)"
