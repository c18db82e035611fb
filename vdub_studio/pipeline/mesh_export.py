"""Mesh export of a dub for VFX artists: the actor's blendshape model and the synthesised meshes.

``.glb`` (glTF 2.0, binary)
    Mesh ``actor_blendshapes``: the actor's personalised neutral face with 52
    morph targets, one per ARKit blendshape, in ARKit order; their names are in
    the mesh's ``extras.targetNames`` (the convention Blender's glTF importer
    and trimesh read). MediaPipe does not track the tongue, so ``tongueOut``
    is a zero target. An animation ``performance`` drives the 52 weights with
    the final (transferred, edited, enforced) curves at the shot's frame rate.
    Then one mesh and node ``frame_NNNNN`` per exported target frame: the
    synthesised canonical mesh of that frame (model plus the closure
    corrective, see :mod:`vdub_studio.synthesis.enforce`), which the weights
    alone do not reproduce when the corrective was needed.
``.obj``
    The same meshes as named objects (``actor_neutral``, one absolute shape
    ``target_<name>`` per blendshape, then ``frame_NNNNN``); OBJ has no morph
    targets.
``.ply``
    One mesh: a single frame (``--frames A:A+1``).

Geometry is in the pose-free canonical face frame (x right, y up, z towards
the viewer), in metres; the mouth-opening triangles of the canonical mesh are
left out, so the lips part. Texture coordinates are the canonical mesh's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib as g
import trimesh

from vdub_studio.capture.canonical import canonical_mesh
from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.errors import VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import Project
from vdub_studio.core.safety import Output, check_outputs
from vdub_studio.pipeline import graph, stages
from vdub_studio.pipeline.dub import project_inputs
from vdub_studio.pipeline.exports import LIVELINK_SHAPES
from vdub_studio.render.mouth import mouth_opening

__all__ = ["MESH_FORMATS", "METRES_PER_CM", "arkit_targets", "write_glb", "export_mesh", "describe"]

#: Output formats by file suffix.
MESH_FORMATS = (".glb", ".obj", ".ply")
#: Canonical centimetres to glTF metres.
METRES_PER_CM = 0.01


def arkit_targets(model) -> tuple[np.ndarray, np.ndarray]:
    """The model's displacements in ARKit order (:data:`LIVELINK_SHAPES`), and the column of each.

    Parameters
    ----------
    model : FaceModel

    Returns
    -------
    shapes : ndarray, shape (52, 468, 3)
        ``B_j`` per ARKit name; zero for a name the model lacks (``tongueOut``).
    columns : ndarray of int, shape (52,)
        Index of each name in ``model.names`` (-1 where it lacks it).
    """
    cols = np.array([model.names.index(n) if n in model.names else -1 for n in LIVELINK_SHAPES])
    shapes = np.zeros((len(LIVELINK_SHAPES),) + model.neutral.shape)
    shapes[cols >= 0] = model.shapes[cols[cols >= 0]]
    return shapes, cols


def _frame_range(frames: tuple[int, int | None] | None, n: int) -> range:
    start, stop = (0, None) if frames is None else frames
    stop = n if stop is None else stop
    if not 0 <= start < stop <= n:
        raise VdubError(f"--frames {start}:{stop} is outside the shot's {n} frames")
    return range(start, stop)


def _triangles() -> tuple[np.ndarray, np.ndarray]:
    mesh = canonical_mesh()
    tri = np.asarray(mesh.triangles, dtype=np.uint32)
    return tri[~mouth_opening(tri)], np.asarray(mesh.uv, dtype=np.float32)


def _trimesh(vertices: np.ndarray, faces: np.ndarray):
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def write_glb(path: Path, *, neutral: np.ndarray, targets: np.ndarray, names: tuple[str, ...],
              faces: np.ndarray, uv: np.ndarray, frames: dict[int, np.ndarray], weights: np.ndarray,
              fps: float) -> None:
    """Write the blendshape model, its weight animation and the frame meshes as one ``.glb``.

    Parameters
    ----------
    path : Path
    neutral : ndarray, shape (v, 3)
        Metres.
    targets : ndarray, shape (k, v, 3)
        Morph target displacements (metres), named by ``names``.
    names : tuple of str, length k
    faces : ndarray, shape (t, 3), uint32
    uv : ndarray, shape (v, 2)
    frames : dict of int to ndarray (v, 3)
        Target frame index -> synthesised mesh (metres).
    weights : ndarray, shape (len(frames), k)
        The morph weights of each exported frame, in ``frames`` order.
    fps : float
    """
    blob = bytearray()
    views: list[g.BufferView] = []
    accessors: list[g.Accessor] = []

    def add(array: np.ndarray, kind: str, component: int, target: int | None, bounds: bool = False) -> int:
        data = np.ascontiguousarray(array)
        while len(blob) % 4:
            blob.append(0)
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes, target=target))
        blob.extend(data.tobytes())
        flat = data.reshape(len(data), -1)
        accessors.append(g.Accessor(
            bufferView=len(views) - 1, componentType=component, count=len(data), type=kind,
            min=flat.min(axis=0).tolist() if bounds else None, max=flat.max(axis=0).tolist() if bounds else None))
        return len(accessors) - 1

    def vec3(a: np.ndarray) -> int:
        return add(np.asarray(a, np.float32), g.VEC3, g.FLOAT, g.ARRAY_BUFFER, bounds=True)

    indices = add(faces.reshape(-1).astype(np.uint32), g.SCALAR, g.UNSIGNED_INT, g.ELEMENT_ARRAY_BUFFER)
    texcoord = add(np.asarray(uv, np.float32), g.VEC2, g.FLOAT, g.ARRAY_BUFFER)

    def primitive(vertices: np.ndarray, morphs=None) -> g.Primitive:
        normals = np.asarray(_trimesh(vertices, faces).vertex_normals, np.float32)
        attrs = g.Attributes(POSITION=vec3(vertices), NORMAL=add(normals, g.VEC3, g.FLOAT, g.ARRAY_BUFFER),
                             TEXCOORD_0=texcoord)
        return g.Primitive(attributes=attrs, indices=indices, targets=morphs or [])

    morphs = [{"POSITION": vec3(d)} for d in targets]
    meshes = [g.Mesh(name="actor_blendshapes", primitives=[primitive(neutral, morphs)],
                     weights=[0.0] * len(names), extras={"targetNames": list(names)})]
    nodes = [g.Node(name="actor_blendshapes", mesh=0)]
    frame_nodes = []
    for t, v in frames.items():
        meshes.append(g.Mesh(name=f"frame_{t:05d}", primitives=[primitive(v)], extras={"frame": int(t)}))
        nodes.append(g.Node(name=f"frame_{t:05d}", mesh=len(meshes) - 1))
        frame_nodes.append(len(nodes) - 1)
    nodes.append(g.Node(name="synthesised_frames", children=frame_nodes))
    animations = []
    if len(frames):
        times = add(np.array(list(frames), np.float32) / np.float32(fps), g.SCALAR, g.FLOAT, None, bounds=True)
        values = add(np.clip(weights, 0.0, None).astype(np.float32).reshape(-1), g.SCALAR, g.FLOAT, None)
        animations.append(g.Animation(
            name="performance", samplers=[g.AnimationSampler(input=times, output=values, interpolation="LINEAR")],
            channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))]))
    while len(blob) % 4:
        blob.append(0)
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator="vdub-studio"), scene=0,
        scenes=[g.Scene(name="dub", nodes=[0, len(nodes) - 1])], nodes=nodes, meshes=meshes,
        accessors=accessors, bufferViews=views, buffers=[g.Buffer(byteLength=len(blob))], animations=animations,
        extras={"units": "metres", "frame_rate": float(fps)})
    gltf.set_binary_blob(bytes(blob))
    gltf.save_binary(str(path))


def export_mesh(project: Project, output: str | Path, *, frames: tuple[int, int | None] | None = None,
                overwrite: bool = False, progress: Progress | None = None) -> Path:
    """Export the actor's blendshape model and the synthesised meshes of an analysed project.

    Parameters
    ----------
    project : Project
        An analysed project (both faces captured).
    output : path
        ``.glb``, ``.obj`` or ``.ply`` (see the module docstring); written
        atomically, never over one of the project's inputs.
    frames : (start, stop) or None
        Half-open range of target frames (stop None: to the end); all by default.
    overwrite : bool
        Replace ``output`` if it exists (otherwise an existing file is refused).
    progress : Progress, optional

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    VdubError
        For another suffix, an output that exists (without ``overwrite``) or is
        one of the project's files, a range outside the shot, a ``.ply`` of
        more than one frame, or a project not analysed yet.
    """
    progress = progress or null_progress()
    out = Path(output)
    fmt = out.suffix.lower()
    check_outputs([Output(out, "-o", suffixes=MESH_FORMATS)], inputs=project_inputs(project),
                  projects=[project.folder], overwrite=overwrite)
    for role in ("target", "dubber"):
        if not stages.track_path(project, role).is_file():
            raise VdubError(f"{project.folder} is not analysed yet: run the analysis (vdub-studio dub or the editor) first")
    state = graph.run(project, until="capture_dubber")
    span = _frame_range(frames, state.target_track.n_frames)
    if fmt == ".ply" and len(span) != 1:
        raise VdubError(f"a .ply file holds one mesh: choose one frame with --frames A:A+1 (asked for {len(span)})")
    motion = graph.run(project, state=state, options=graph.RunOptions(detect=False),
                       progress=progress.sub(0.0, 0.7, "motion")).motion
    model = motion.target_model
    geo = motion.synthesised_geometry(slice(span.start, span.stop))
    keep = np.isfinite(geo).all(axis=(1, 2))
    meshes = {t: geo[i] * METRES_PER_CM for i, t in enumerate(span) if keep[i]}
    if not meshes:
        raise VdubError(f"no frame in {span.start}:{span.stop} has a face to export")
    faces, uv = _triangles()
    shapes, cols = arkit_targets(model)
    progress.update(0.8, message="writing meshes")
    with atomic_path(out) as tmp:
        if fmt == ".glb":
            beta = np.asarray(motion.enforcement.beta[span.start:span.stop], np.float64)[keep]
            w = np.where(cols >= 0, beta[:, np.maximum(cols, 0)], 0.0)
            write_glb(tmp, neutral=model.neutral * METRES_PER_CM, targets=shapes * METRES_PER_CM,
                      names=LIVELINK_SHAPES, faces=faces, uv=uv, frames=meshes, weights=w, fps=state.target_fps)
        elif fmt == ".obj":
            scene = trimesh.Scene()
            scene.add_geometry(_trimesh(model.neutral * METRES_PER_CM, faces), geom_name="actor_neutral")
            for name, d in zip(LIVELINK_SHAPES, shapes):
                scene.add_geometry(_trimesh((model.neutral + d) * METRES_PER_CM, faces), geom_name=f"target_{name}")
            for t, v in meshes.items():
                scene.add_geometry(_trimesh(v, faces), geom_name=f"frame_{t:05d}")
            tmp.write_text(trimesh.exchange.obj.export_obj(scene, include_normals=True, include_texture=False))
        else:
            (t, v), = meshes.items()
            m = _trimesh(v, faces)
            m.metadata["frame"] = int(t)
            tmp.write_bytes(m.export(file_type="ply"))
    progress.update(1.0, message="meshes written")
    return out


def describe(path: str | Path) -> dict:
    """A short JSON-ready summary of what an exported ``.glb`` holds (for the command line)."""
    gltf = g.GLTF2().load(str(path))
    model = gltf.meshes[0]
    return {"targets": len(model.primitives[0].targets), "target_names": len((model.extras or {}).get("targetNames", [])),
            "frames": sum(1 for m in gltf.meshes if (m.name or "").startswith("frame_")),
            "animations": len(gltf.animations)}

