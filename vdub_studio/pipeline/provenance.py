"""Content credentials (C2PA) on every export: what was altered, from what, with whose consent.

An exported shot shows a performer saying words they never said. Every
export therefore carries a C2PA manifest made with ``c2pa-python``
(``docs/provenance.md``):

- the digital source type of media composited with trained algorithmic
  media (IPTC ``compositeWithTrainedAlgorithmicMedia``) on the edit action;
- the actions: the target shot opened, the dubbed audio placed, the mouth
  region re-synthesised, with the frames (C2PA ``frame`` ranges) and the
  region (a ``spatial`` rectangle in pixels, per run of frames) it covers;
- the tool and its version (the claim generator and the action's agent);
- the ingredients: the target shot, the dubber clip and the dub audio, each
  referenced by its SHA-256;
- the project's consent records (``com.vdub-studio.consent``).

MP4 and MOV carry the manifest inside the file (a ``uuid`` box, BMFF hash
binding). A PNG sequence carries two extra files in its folder:
``manifest.json``, the index of every file of the sequence with its SHA-256,
and ``manifest.c2pa``, a detached C2PA manifest whose hard binding is the
index; so a changed frame breaks the index and a changed index breaks the
manifest.

The hook is :func:`attach_provenance`, called once a finished output is
published; :func:`read_provenance` reads the manifest of any file back.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import mimetypes
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import c2pa
import numpy as np

from vdub_studio import __version__
from vdub_studio.core.atomic import atomic_path, atomic_write_text
from vdub_studio.core.consent import consent_warning
from vdub_studio.core.errors import VdubError
from vdub_studio.core.project import Project, file_sha256
from vdub_studio.core.safety import PNG_SEQUENCE_NAME, SEQUENCE_FORMATS
from vdub_studio.pipeline import stages
from vdub_studio.pipeline.signing import Credentials, credentials

TOOL = "VDub Studio"
IPTC = "http://cv.iptc.org/newscodes/digitalsourcetype/"
#: Media composited from captured media and media made by a trained model.
COMPOSITE_TRAINED = IPTC + "compositeWithTrainedAlgorithmicMedia"
DIGITAL_CAPTURE = IPTC + "digitalCapture"
#: Labels of the assertions VDub Studio adds beside the C2PA standard ones.
CONSENT_LABEL = "com.vdub-studio.consent"
SIGNING_LABEL = "com.vdub-studio.signing"
#: Names of the two provenance files of a PNG sequence (see ``core/safety.py`` PNG_SEQUENCE_NAME).
SEQUENCE_INDEX, SEQUENCE_SIDECAR = "manifest.json", "manifest.c2pa"
SEQUENCE_INDEX_FORMAT = "vdub-studio png sequence index"
#: Container MIME types of the formats that embed the manifest.
EMBED_MIME = {"mp4": "video/mp4", "prores": "video/quicktime", "prores4444": "video/quicktime",
              "dnxhr": "video/quicktime"}


@dataclass(frozen=True)
class ProvenanceResult:
    """What :func:`attach_provenance` did.

    ``manifest`` is the manifest definition that was signed; ``signed_by``
    the sentence of :meth:`Credentials.describe`; ``files`` what now carries it.
    """

    manifest: dict
    signed_by: str
    local_certificate: bool
    files: tuple[Path, ...]


def _mime(path: Path) -> str:
    guess, _ = mimetypes.guess_type(path.name)
    return guess or "application/octet-stream"


def frame_runs(valid: np.ndarray, start: int, stop: int) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of True frames of ``valid`` within ``[start, stop)``.

    Examples
    --------
    >>> frame_runs(np.array([0, 1, 1, 0, 1], bool), 0, 5)
    [(1, 3), (4, 5)]
    >>> frame_runs(np.array([1, 1, 1], bool), 1, 3)
    [(1, 3)]
    """
    v = np.zeros(max(stop - start, 0) + 2, bool)
    seg = np.asarray(valid[start:stop], bool)
    v[1:1 + len(seg)] = seg
    d = np.flatnonzero(np.diff(v.astype(np.int8)))
    return [(start + int(a), start + int(b)) for a, b in zip(d[::2], d[1::2])]


def mouth_box(landmarks: np.ndarray, width: int, height: int) -> tuple[int, int, int, int] | None:
    """Pixel box ``(x, y, w, h)`` that holds the lower face (below the nose tip) over all given frames.

    That is the region the render may change: mouth, jaw and cheeks (the
    mouth mask reaches up to the nose tip, ``docs/architecture.md``).

    Examples
    --------
    >>> lm = np.zeros((1, 478, 3), np.float32); lm[0, :, 1] = np.linspace(0, 100, 478)
    >>> lm[0, :, 0] = 20.0; lm[0, 1, :2] = (30.0, 50.0); lm[0, 400, 0] = 60.0
    >>> mouth_box(lm, 200, 200)
    (20, 50, 41, 49)
    """
    lm = np.asarray(landmarks, np.float64)[:, :468, :2]
    if lm.size == 0:
        return None
    below = lm[:, :, 1] >= lm[:, 1:2, 1]
    xs, ys = lm[..., 0][below], lm[..., 1][below]
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    if xs.size == 0 or ys.size == 0:
        return None
    x0, y0 = int(np.clip(np.floor(xs.min()), 0, width - 1)), int(np.clip(np.floor(ys.min()), 0, height - 1))
    x1, y1 = int(np.clip(np.ceil(xs.max()), 0, width - 1)), int(np.clip(np.ceil(ys.max()), 0, height - 1))
    return x0, y0, x1 - x0 + 1, y1 - y0 + 1


def altered_regions(project: Project, start: int, stop: int, *, x_offset: int = 0) -> list[dict]:
    """C2PA ``changes`` of the render: one region of interest per run of re-synthesised frames.

    A frame is re-synthesised where the target's face was tracked (elsewhere
    the original passes through, ``docs/architecture.md``). Each entry holds a
    ``frame`` range (``end`` inclusive, as C2PA counts) and a ``spatial``
    rectangle in pixels; ``x_offset`` shifts it (the result panel of a
    side-by-side review).
    """
    track = stages.load_track(project, "target")
    if track is None:
        return []
    changes = []
    for a, b in frame_runs(track.valid, start, min(stop, track.n_frames)):
        box = mouth_box(track.landmarks[a:b][track.valid[a:b]], track.width, track.height)
        region: list[dict[str, Any]] = [{"type": "frame", "frame": {"start": a, "end": b - 1}}]
        if box is not None:
            x, y, w, h = box
            region.append({"type": "spatial", "shape": {
                "type": "rectangle", "unit": "pixel", "origin": {"x": x + x_offset, "y": y},
                "width": w, "height": h}})
        changes.append({"description": f"mouth region re-synthesised, frames {a}-{b - 1}", "region": region})
    return changes


def shift_changes(changes: list[dict], frames: int) -> list[dict]:
    """``changes`` with their frame ranges moved by ``frames`` (a shot placed later in a joined output).

    Examples
    --------
    >>> ch = [{"description": "", "region": [{"type": "frame", "frame": {"start": 0, "end": 9}}]}]
    >>> shift_changes(ch, 40)[0]["region"][0]["frame"]
    {'start': 40, 'end': 49}
    """
    out = []
    for ch in changes:
        region = [({**r, "frame": {"start": r["frame"]["start"] + frames, "end": r["frame"]["end"] + frames}}
                   if r.get("type") == "frame" else r) for r in ch["region"]]
        a = next(r["frame"] for r in region if r.get("type") == "frame")
        out.append({"description": f"mouth region re-synthesised, frames {a['start']}-{a['end']}", "region": region})
    return out


def _ingredient(label: str, title: str, path: Path, sha256: str, size: int, relationship: str, role: str) -> dict:
    return {"title": title, "format": _mime(path), "relationship": relationship, "label": label,
            "instance_id": f"sha256:{sha256}", "description": role,
            "metadata": {"com.vdub-studio.sha256": sha256, "com.vdub-studio.size": str(size)}}


def build_manifest(project: Project, title: str, *, changes: list[dict], creds: Credentials,
                   review: bool = False) -> dict:
    """The C2PA manifest definition of an export of ``project`` (see the module docstring).

    Parameters
    ----------
    project : Project
    title : str
        Name of the exported file or folder.
    changes : list of dict
        :func:`altered_regions`; empty when the picture passes through unchanged.
    creds : Credentials
        Who signs (a local certificate is declared unverified in the manifest).
    review : bool
        The export is a side-by-side review (original | dubber | result).
    """
    agent = {"name": TOOL, "version": __version__}
    ingredients = [_ingredient("target", project.target_path().name, project.target_path(), project.target.sha256,
                               project.target.size, "parentOf", "the target shot (the actor's performance)")]
    if project.dubber is not None:
        ingredients.append(_ingredient("dubber", project.dubber_path().name, project.dubber_path(),
                                       project.dubber.sha256, project.dubber.size, "componentOf",
                                       "the dubber's recording: its mouth motion drives the re-synthesis"))
    dub_id = "dubber"
    if project.dub_audio is not None:
        ingredients.append(_ingredient("dub", project.dub_audio_path().name, project.dub_audio_path(),
                                       project.dub_audio.sha256, project.dub_audio.size, "componentOf",
                                       "the dubbed audio track"))
        dub_id = "dub"
    actions: list[dict[str, Any]] = [
        {"action": "c2pa.opened", "softwareAgent": agent, "digitalSourceType": DIGITAL_CAPTURE,
         "parameters": {"ingredientIds": ["target"]}},
        {"action": "c2pa.placed", "softwareAgent": agent, "parameters": {"ingredientIds": [dub_id]},
         "description": "the dubbed audio replaces the shot's sound"},
    ]
    if changes:
        actions.append({"action": "c2pa.edited", "softwareAgent": agent, "digitalSourceType": COMPOSITE_TRAINED,
                        "description": "visual dubbing: the performer's mouth region was re-synthesised from a "
                                       "model fitted to their own footage, driven by "
                                       + ("the dubber's performance" if project.dubber is not None else
                                          "the dubbed audio alone (the performer's own frames chosen for its "
                                          "sounds)") + ", so that the lips match the dubbed audio",
                        "parameters": {"ingredientIds": ["dubber" if project.dubber is not None else dub_id]},
                        "changes": changes})
    if review:
        actions.append({"action": "c2pa.edited", "softwareAgent": agent,
                        "description": "side-by-side review render: original | dubber | result"})
    consent = {"records": [r.to_dict() for r in project.consent]}
    missing = consent_warning(project.consent)
    if missing:
        consent["missing"] = "no consent record was given for the performer whose face is altered"
    signing = {"certificate": "local, unverified: made by VDub Studio on the exporting machine; no one vouches "
                              "for the signer" if creds.local else "configured by the user",
               "signer": creds.subject}
    return {
        "claim_generator_info": [agent],
        "title": title,
        "ingredients": ingredients,
        "assertions": [
            {"label": "c2pa.actions.v2", "data": {"actions": actions}},
            {"label": CONSENT_LABEL, "data": consent},
            {"label": SIGNING_LABEL, "data": signing},
        ],
    }


def _signer(creds: Credentials):
    try:
        alg = getattr(c2pa.C2paSigningAlg, creds.alg)
        return c2pa.Signer.from_info(c2pa.C2paSignerInfo(alg, creds.chain, creds.key, creds.tsa_url))
    except c2pa.C2paError as exc:
        raise VdubError(f"cannot sign with the certificate {creds.source}: {exc}") from None


def attach_provenance(project: Project, output: Path, fmt: str, *, frames: tuple[int, int], altered: bool = True,
                      review: bool = False, x_offset: int = 0, creds: Credentials | None = None,
                      changes: list[dict] | None = None) -> ProvenanceResult:
    """Sign a published export with its content credentials (in the file, or beside a PNG sequence).

    Parameters
    ----------
    project : Project
    output : Path
        The finished MP4/MOV file, or PNG sequence folder.
    fmt : {"mp4", "prores", "png"}
    frames : (start, stop)
        Target frames the export holds.
    altered : bool
        The mouth was re-synthesised (False: the original frames with the dub's sound).
    review : bool
        A side-by-side review render; ``x_offset`` is the left edge of its result panel.
    creds : Credentials, optional
        :func:`~vdub_studio.pipeline.signing.credentials` when omitted.
    changes : list of dict, optional
        The regions of interest, when the caller knows them better than
        :func:`altered_regions` of ``project`` (an output joined from several shots).

    Raises
    ------
    VdubError
        If signing fails; the output is then as it was before the call.
    """
    creds = creds or credentials()
    output = Path(output)
    if changes is None:
        changes = altered_regions(project, *frames, x_offset=x_offset) if altered else []
    manifest = build_manifest(project, output.name, changes=changes, creds=creds, review=review)
    signer = _signer(creds)
    try:
        builder = c2pa.Builder(manifest)
        if fmt in SEQUENCE_FORMATS:
            files = _sign_sequence(builder, signer, output)
        elif fmt in EMBED_MIME:
            with atomic_path(output) as tmp:
                with open(output, "rb") as src, open(tmp, "w+b") as dst:
                    builder.sign(signer, EMBED_MIME[fmt], src, dst)
                shutil.copymode(output, tmp)
            files = (output,)
        else:
            raise ValueError(f"no content credentials for the format {fmt!r}")
    except c2pa.C2paError as exc:
        raise VdubError(f"cannot attach the content credentials to {output}: {exc}") from None
    finally:
        signer.close()
    return ProvenanceResult(manifest, creds.describe(), creds.local, files)


def publish_provenance(project: Project, output: Path, fmt: str, **kwargs) -> ProvenanceResult:
    """:func:`attach_provenance` on an output this run has just published; on failure the output goes too.

    An export that was meant to carry content credentials and does not would
    pass for an unaltered shot; so it is removed (it is this run's own file,
    ``docs/safety.md``) and the error says why.
    """
    try:
        return attach_provenance(project, output, fmt, **kwargs)
    except BaseException:
        with contextlib.suppress(OSError):
            out = Path(output)
            if out.is_dir() and not out.is_symlink():
                # the run's own frames go; the folder may be the user's (an empty folder they
                # named as the output), so it stays
                for entry in out.iterdir():
                    if PNG_SEQUENCE_NAME.match(entry.name) and entry.is_file() and not entry.is_symlink():
                        entry.unlink()
            else:
                out.unlink()
        raise


def sequence_index(folder: Path) -> dict:
    """The index of a PNG sequence folder: every frame and the audio with its SHA-256."""
    names = sorted(e.name for e in folder.iterdir() if e.is_file() and e.name not in (SEQUENCE_INDEX, SEQUENCE_SIDECAR))
    return {"format": SEQUENCE_INDEX_FORMAT, "version": 1, "manifest": SEQUENCE_SIDECAR,
            "files": [{"name": n, "sha256": file_sha256(folder / n)} for n in names]}


def _sign_sequence(builder, signer, folder: Path) -> tuple[Path, Path]:
    text = json.dumps(sequence_index(folder), indent=1) + "\n"
    builder.set_no_embed()
    manifest = builder.sign(signer, "application/octet-stream", io.BytesIO(text.encode()), io.BytesIO())
    index, sidecar = folder / SEQUENCE_INDEX, folder / SEQUENCE_SIDECAR
    try:
        atomic_write_text(index, text)
        with atomic_path(sidecar) as tmp:
            tmp.write_bytes(manifest)
    except BaseException:
        for p in (index, sidecar):
            with contextlib.suppress(OSError):
                p.unlink()
        raise
    return index, sidecar


# ------------------------------------------------------------------ reading back


@dataclass
class ProvenanceReport:
    """The content credentials of a file as read back.

    Parameters
    ----------
    path : Path
    state : str
        C2PA validation state: ``Trusted``, ``Valid`` (signature and binding
        intact, signer not on a trust list here) or ``Invalid``.
    store : dict
        The manifest store as ``c2pa.Reader.json()`` gives it.
    failures : list of dict
        Validation failures (``code``, ``explanation``) of the active manifest.
    sequence_problems : list of str
        For a PNG sequence: files missing, added or changed against its index.
    """

    path: Path
    state: str
    store: dict
    failures: list[dict] = field(default_factory=list)
    sequence_problems: list[str] = field(default_factory=list)

    @property
    def active(self) -> dict:
        """The active manifest (the latest one in the file)."""
        return self.store.get("manifests", {}).get(self.store.get("active_manifest", ""), {})

    @property
    def intact(self) -> bool:
        """Whether the signature, the hard binding and (for a sequence) every file check out."""
        tamper = [f for f in self.failures if f.get("code") != "signingCredential.untrusted"]
        return self.state in ("Valid", "Trusted") and not tamper and not self.sequence_problems

    def to_dict(self) -> dict:
        """Everything, for ``--json``."""
        return {"path": str(self.path), "validation_state": self.state, "intact": self.intact,
                "failures": self.failures, "sequence_problems": self.sequence_problems, "manifest_store": self.store}


def read_provenance(path: str | os.PathLike) -> ProvenanceReport:
    """Read and validate the content credentials of ``path`` (any file, or a PNG sequence folder).

    Raises
    ------
    VdubError
        If the file does not exist, cannot be read, or carries no C2PA manifest.
    """
    path = Path(path)
    if not path.exists():
        raise VdubError(f"{path} does not exist")
    problems: list[str] = []
    try:
        if path.is_dir():
            index, sidecar = path / SEQUENCE_INDEX, path / SEQUENCE_SIDECAR
            if not sidecar.is_file() or not index.is_file():
                raise VdubError(f"{path} carries no content credentials (no {SEQUENCE_SIDECAR} and "
                                f"{SEQUENCE_INDEX} in the folder)")
            data = index.read_bytes()
            reader = c2pa.Reader("application/octet-stream", io.BytesIO(data), sidecar.read_bytes())
            problems = _sequence_problems(path, data)
        else:
            mime = _mime(path)
            with open(path, "rb") as fh:
                reader = c2pa.Reader.try_create(mime if mime != "application/octet-stream" else None, fh)
                if reader is None:
                    raise VdubError(f"{path} carries no content credentials (no C2PA manifest)")
        with reader:
            store = json.loads(reader.json())
            state = reader.get_validation_state() or "Invalid"
            results = reader.get_validation_results() or {}
    except c2pa.C2paError as exc:
        text = str(exc)
        if "NotSupported" in type(exc).__name__ or text.startswith("NotSupported"):
            raise VdubError(f"{path} carries no content credentials (C2PA manifests cannot be stored in "
                            f"{_mime(path)} files)") from None
        if "ManifestNotFound" in type(exc).__name__ or "JUMBF" in text or "not found" in text.lower():
            raise VdubError(f"{path} carries no content credentials (no C2PA manifest)") from None
        raise VdubError(f"cannot read the content credentials of {path}: {text}") from None
    except OSError as exc:
        raise VdubError(f"cannot read {path}: {exc.strerror or exc}") from None
    failures = list(results.get("activeManifest", {}).get("failure", []))
    return ProvenanceReport(path, state, store, failures, problems)


def _sequence_problems(folder: Path, index_bytes: bytes) -> list[str]:
    try:
        index = json.loads(index_bytes)
        listed = {f["name"]: f["sha256"] for f in index["files"]}
    except (ValueError, KeyError, TypeError):
        return [f"{SEQUENCE_INDEX} is not a sequence index"]
    out = []
    present = {e.name for e in folder.iterdir() if e.is_file() and e.name not in (SEQUENCE_INDEX, SEQUENCE_SIDECAR)}
    for name in sorted(present - set(listed)):
        out.append(f"{name} was added after the export")
    for name, sha in sorted(listed.items()):
        if name not in present:
            out.append(f"{name} is missing")
        elif file_sha256(folder / name) != sha:
            out.append(f"{name} was changed after the export")
    return out


def describe_report(report: ProvenanceReport) -> list[str]:
    """Lines for a person: who signed, whether it is intact, what was done, from what, with whose consent."""
    m = report.active
    sig = m.get("signature_info", {})
    gen = ", ".join(f"{g.get('name', '?')} {g.get('version', '')}".strip() for g in m.get("claim_generator_info", []))
    lines = [f"file: {report.path}", f"title: {m.get('title', '')}", f"made with: {gen or m.get('claim_generator', '?')}"]
    signer = f"{sig.get('common_name', '?')} ({sig.get('issuer', '?')})"
    if sig.get("time"):
        signer += f", {sig['time']}"
    lines.append(f"signed by: {signer}")
    if report.intact:
        trust = "trusted signer" if report.state == "Trusted" else "signer not on a trust list here: unverified"
        lines.append(f"validation: intact (signature and content match; {trust})")
    else:
        why = [f.get("explanation") or f.get("code") for f in report.failures if f.get("code") != "signingCredential.untrusted"]
        lines.append("validation: NOT INTACT - " + "; ".join(why + report.sequence_problems))
    for a in m.get("assertions", []):
        label, data = a.get("label", ""), a.get("data", {})
        if label.startswith("c2pa.actions"):
            for act in data.get("actions", []):
                src = act.get("digitalSourceType", "")
                line = f"action: {act.get('action')}"
                if src:
                    line += f" [{src.rsplit('/', 1)[-1]}]"
                if act.get("description"):
                    line += f" - {act['description']}"
                lines.append(line)
                for ch in act.get("changes", []):
                    parts = []
                    for r in ch.get("region", []):
                        if r.get("type") == "frame":
                            parts.append(f"frames {r['frame'].get('start')}-{r['frame'].get('end')}")
                        elif r.get("type") == "spatial":
                            s = r.get("shape", {})
                            o = s.get("origin", {})
                            parts.append(f"{s.get('width')}x{s.get('height')} px at {o.get('x')},{o.get('y')}")
                    lines.append("  region: " + ", ".join(parts))
        elif label == CONSENT_LABEL:
            recs = data.get("records", [])
            if not recs:
                lines.append("consent: NONE RECORDED")
            for r in recs:
                lines.append(f"consent: {r.get('performer')} - agreement {r.get('agreement')} (recorded by "
                             f"{r.get('recorded_by')}, {r.get('recorded_at')})")
        elif label == SIGNING_LABEL:
            lines.append(f"certificate: {data.get('certificate')}")
    for ing in m.get("ingredients", []):
        sha = ing.get("metadata", {}).get("com.vdub-studio.sha256") or ing.get("instance_id", "")
        lines.append(f"ingredient: {ing.get('title')} ({ing.get('relationship')}) {sha}")
    return lines
