"""The ``vdub-studio`` command.

With no arguments it opens the editor. Subcommands run the pipeline from a
terminal, with progress bars on every long step. Any
:class:`~vdub_studio.core.errors.VdubError` is printed as one line on stderr
and gives exit status 2; a cancelled run (Ctrl-C) gives 130 and leaves no
partial output.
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
from vdub_studio.core.errors import Cancelled, VdubError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vdub-studio", description="Visual dubbing: make an actor speak the dub.")
    p.add_argument("--version", action="version", version=f"vdub-studio {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    g = sub.add_parser("gui", help="open the editor (the default with no command)")
    g.add_argument("project", nargs="?", type=Path, help="a NAME.vdub project folder to open")

    d = sub.add_parser("dub", help="run the whole pipeline on a target shot and a dubber clip")
    d.add_argument("target", type=Path, help="the actor's shot (video)")
    d.add_argument("dubber", type=Path, help="the dubber's recording (video with the dubbed voice)")
    d.add_argument("--script", type=Path, help="text file with the dubbed script (improves lip events)")
    d.add_argument("--dub-audio", type=Path, help="dubbed audio to use instead of the dubber clip's")
    d.add_argument("--language", default="en", metavar="CODE",
                   help="language of the dub (default en). The speech model is US English: for any other "
                        "language the lip events come from the dubber's lips first")
    d.add_argument("-o", "--output", type=Path, required=True, help="output video (.mp4, .mov, or a folder for png)")
    d.add_argument("--project", type=Path, help="project folder to create or reuse (default: OUTPUT.vdub beside it)")
    d.add_argument("--format", choices=("mp4", "prores", "png"), help="output format (default: from the extension)")
    d.add_argument("--target-face", metavar="N|X,Y",
                   help="which face to dub when the shot shows several: N counts from the left, X,Y is a pixel on it")
    d.add_argument("--dubber-face", metavar="N|X,Y", help="which face of the dubber clip to follow")
    d.add_argument("--review", type=Path, metavar="FILE", help="also write a side-by-side review render")
    d.add_argument("--quiet", action="store_true", help="no progress bars")

    r = sub.add_parser("render", help="render a project to a video")
    r.add_argument("project", type=Path)
    r.add_argument("-o", "--output", type=Path, required=True)
    r.add_argument("--format", choices=("mp4", "prores", "png"))
    r.add_argument("--range", help="frames START:STOP of the target to render (STOP exclusive)")
    r.add_argument("--review", action="store_true", help="side-by-side review render: original | dubber | result")
    r.add_argument("--quiet", action="store_true")

    i = sub.add_parser("info", help="print what a project holds")
    i.add_argument("project", type=Path)
    i.add_argument("--json", action="store_true", help="print one JSON object")

    c = sub.add_parser("contact-sheet", help="write a PNG of original/dubber/composite frames around every closure")
    c.add_argument("project", type=Path)
    c.add_argument("-o", "--output", type=Path, required=True, help="the PNG to write")
    c.add_argument("--columns", type=int, default=5, help="frames per closure")
    c.add_argument("--cell", type=int, default=160, help="size of each cell in pixels")
    c.add_argument("--max-events", type=int, default=12, help="at most this many closures")
    c.add_argument("--quiet", action="store_true")

    e = sub.add_parser("events", help="list a project's lip events, or exchange them with a TextGrid")
    e.add_argument("project", type=Path)
    e.add_argument("--export", type=Path, metavar="FILE", help="write words, phones and events to a TextGrid")
    e.add_argument("--import", dest="import_", type=Path, metavar="FILE",
                   help="replace the project's events with those of a TextGrid (marked imported)")

    x = sub.add_parser("export-mesh", help="write the actor's blendshape model and the synthesised meshes (.glb/.obj/.ply)")
    x.add_argument("project", type=Path)
    x.add_argument("-o", "--output", type=Path, required=True, help="FILE.glb, FILE.obj or FILE.ply")
    x.add_argument("--frames", metavar="A:B", help="target frames A (included) to B (excluded); all by default")
    x.add_argument("--quiet", action="store_true")

    b = sub.add_parser("bench", help="run a named benchmark and print its figures")
    b.add_argument("name", help="benchmark name (see `vdub-studio bench list`)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--testdata", type=Path, help="test material folder (default: $VDUB_TESTDATA or ../shared/testdata)")

    m = sub.add_parser("models", help="manage the model files")
    msub = m.add_subparsers(dest="models_command", metavar="ACTION")
    mf = msub.add_parser("fetch", help="obtain and verify the face model (cached per user)")
    mf.add_argument("--force", action="store_true", help="fetch again even if cached")
    mf.add_argument("--quiet", action="store_true")
    msub.add_parser("path", help="print where the face model is")
    return p


def _format_for(output: Path, explicit: str | None) -> str:
    if explicit:
        return explicit
    ext = output.suffix.lower()
    if ext in (".mov",):
        return "prores"
    if ext in ("", ".png") or output.is_dir():
        return "png"
    return "mp4"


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
    print("usage: vdub-studio models {fetch,path}", file=sys.stderr)
    return 2


def _parse_range(text: str | None) -> tuple[int, int | None] | None:
    if not text:
        return None
    try:
        a, _, b = text.partition(":")
        start = int(a) if a else 0
        stop = int(b) if b else None
    except ValueError:
        raise VdubError(f"--range must look like START:STOP (frames), got {text!r}") from None
    if start < 0 or (stop is not None and stop <= start):
        raise VdubError(f"--range {text!r} is empty or negative")
    return start, stop


def _parse_face(text: str | None):
    if text is None:
        return None
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        raise VdubError(f"a face is chosen by N or X,Y (pixels), got {text!r}") from None
    if len(parts) == 1 and parts[0] >= 0 and parts[0].is_integer():
        return int(parts[0])
    if len(parts) == 2:
        return (parts[0], parts[1])
    raise VdubError(f"a face is chosen by N or X,Y (pixels), got {text!r}")


def _cmd_dub(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.pipeline.dub import check_output_not_input, dub

    fmt = _format_for(args.output, args.format)
    if args.review is not None:  # refused before the work, not after it
        check_output_not_input(args.review, [("target", args.target), ("dubber", args.dubber),
                                             ("dub audio", args.dub_audio)])
    script = None
    if args.script is not None:
        if not args.script.is_file():
            raise VdubError(f"script file not found: {args.script}")
        script = args.script.read_text(encoding="utf-8").strip()
    faces = {"target_face": _parse_face(args.target_face), "dubber_face": _parse_face(args.dubber_face)}
    english = args.language.lower().replace("_", "-").split("-")[0] == "en"
    result = dub(args.target, args.dubber, output=args.output, script=script, dub_audio=args.dub_audio,
                 project_dir=args.project, fmt=fmt, faces=faces, english=english,
                 step=lambda label: progress_bar(label, quiet=args.quiet))
    print(f"wrote {result.output} ({result.frames} frames); project {result.project.folder}")
    if args.review is not None:
        from vdub_studio.cli.progress import progress_bar
        from vdub_studio.pipeline.dub import render_project

        with progress_bar("review render", quiet=args.quiet) as prog:
            render_project(result.project, args.review, fmt=_format_for(args.review, None), review=True, progress=prog)
        print(f"wrote {args.review}")
    return 0


def _cmd_render(args) -> int:
    from vdub_studio.cli.progress import progress_bar
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import check_output_writable, render_project

    fmt = _format_for(args.output, args.format)
    frame_range = _parse_range(args.range)
    proj = Project.load(args.project)
    check_output_writable(args.output, fmt, proj)
    with progress_bar("rendering", quiet=args.quiet) as prog:
        n = render_project(proj, args.output, fmt=fmt, frame_range=frame_range, review=args.review, progress=prog)
    print(f"wrote {args.output} ({n} frames)")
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
    from vdub_studio.pipeline.contact import contact_sheet
    from vdub_studio.pipeline.session import Session

    session = Session.open(args.project)
    try:
        with progress_bar("contact sheet", quiet=args.quiet) as prog:
            out = contact_sheet(session, args.output, columns=args.columns, cell=args.cell,
                                max_events=args.max_events, progress=prog)
    finally:
        session.close()
    print(f"wrote {out}")
    return 0


def _cmd_events(args) -> int:
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.textgrids import export_events, import_events

    proj = Project.load(args.project)
    if args.import_ is not None:
        n = import_events(proj, args.import_)
        print(f"imported {n} events from {args.import_}")
    if args.export is not None:
        export_events(proj, args.export)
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
    testdata = args.testdata or bench.testdata_dir()
    if not testdata.is_dir():
        raise VdubError(f"test material not found at {testdata} (set VDUB_TESTDATA or pass --testdata)")
    with progress_bar(f"bench {args.name}", quiet=args.json) as prog:
        figures = module.run(testdata=testdata, progress=prog)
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
        out = export_mesh(proj, args.output, frames=frames, progress=prog)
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
    handlers = {"dub": _cmd_dub, "render": _cmd_render, "info": _cmd_info, "bench": _cmd_bench,
                "models": _cmd_models, "contact-sheet": _cmd_contact_sheet, "events": _cmd_events,
                "export-mesh": _cmd_export_mesh, "gui": _cmd_gui, None: _cmd_gui}
    try:
        return handlers[args.command](args)
    except VdubError as exc:
        print(f"vdub-studio: error: {exc}", file=sys.stderr)
        return 2
    except (Cancelled, KeyboardInterrupt):
        print("vdub-studio: cancelled", file=sys.stderr)
        return 130
