"""The canonical face mesh of the FaceLandmarker bundle.

The bundle (a zip archive) holds ``geometry_pipeline_metadata_landmarks.binarypb``,
a serialised MediaPipe ``GeometryPipelineMetadata`` message::

    message GeometryPipelineMetadata {
      optional Mesh3d canonical_mesh = 1;
      repeated WeightedLandmarkRef procrustes_landmark_basis = 2;
      optional InputSource input_source = 3;
    }
    message Mesh3d {
      optional VertexType vertex_type = 1;      // 0: VERTEX_PT (x, y, z, u, v)
      optional PrimitiveType primitive_type = 2; // 0: TRIANGLE
      repeated float vertex_buffer = 3;
      repeated uint32 index_buffer = 4;
    }
    message WeightedLandmarkRef {
      optional uint32 landmark_id = 1;
      optional float weight = 2;
    }

It is read here with a small protobuf wire-format reader (:func:`parse_message`),
so no protobuf runtime or generated code is needed. The mesh defines the
project's topology (468 vertices, 898 triangles), texture space (UV) and the
rigid points used for pose normalisation.
"""

from __future__ import annotations

import functools
import struct
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdub_studio.core.arrays import readonly
from vdub_studio.core.errors import ModelError
from vdub_studio.core.face_geometry import N_VERTICES

METADATA_MEMBER = "geometry_pipeline_metadata_landmarks.binarypb"
N_TRIANGLES = 898

# Wire types of the protobuf encoding.
VARINT, I64, LEN, I32 = 0, 1, 2, 5


def read_varint(buf: bytes, pos: int) -> tuple[int, int]:
    """Decode a base-128 varint at ``pos``; return ``(value, next_pos)``."""
    result = shift = 0
    while True:
        if pos >= len(buf):
            raise ValueError("truncated varint")
        b = buf[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, pos
        shift += 7
        if shift > 63:
            raise ValueError("varint longer than 10 bytes")


def iter_fields(buf: bytes) -> Iterator[tuple[int, int, int | bytes]]:
    """Yield ``(field_number, wire_type, value)`` for each field of a message.

    ``value`` is an int for VARINT, the raw bytes for LEN, I32 and I64.

    Examples
    --------
    >>> list(iter_fields(bytes([0x08, 0x96, 0x01, 0x12, 0x02, 0x68, 0x69])))
    [(1, 0, 150), (2, 2, b'hi')]
    """
    pos, n = 0, len(buf)
    while pos < n:
        key, pos = read_varint(buf, pos)
        num, wt = key >> 3, key & 7
        if wt == VARINT:
            val, pos = read_varint(buf, pos)
            yield num, wt, val
        elif wt == LEN:
            size, pos = read_varint(buf, pos)
            if pos + size > n:
                raise ValueError(f"field {num}: length {size} runs past the end")
            yield num, wt, buf[pos:pos + size]
            pos += size
        elif wt == I32:
            if pos + 4 > n:
                raise ValueError(f"field {num}: truncated fixed32")
            yield num, wt, buf[pos:pos + 4]
            pos += 4
        elif wt == I64:
            if pos + 8 > n:
                raise ValueError(f"field {num}: truncated fixed64")
            yield num, wt, buf[pos:pos + 8]
            pos += 8
        else:
            raise ValueError(f"field {num}: unsupported wire type {wt}")


def parse_message(buf: bytes) -> dict[int, list[tuple[int, int | bytes]]]:
    """Group a message's fields by number: ``{num: [(wire_type, value), ...]}``."""
    out: dict[int, list[tuple[int, int | bytes]]] = {}
    for num, wt, val in iter_fields(buf):
        out.setdefault(num, []).append((wt, val))
    return out


def repeated_floats(entries: list[tuple[int, int | bytes]]) -> np.ndarray:
    """Values of a repeated ``float`` field, packed or not."""
    parts = []
    for wt, val in entries:
        if wt == LEN:
            if len(val) % 4:
                raise ValueError("packed float field length is not a multiple of 4")
            parts.append(np.frombuffer(val, dtype="<f4"))
        elif wt == I32:
            parts.append(np.frombuffer(val, dtype="<f4"))
        else:
            raise ValueError(f"float field with wire type {wt}")
    return np.concatenate(parts).astype(np.float32) if parts else np.zeros(0, np.float32)


def repeated_varints(entries: list[tuple[int, int | bytes]]) -> np.ndarray:
    """Values of a repeated varint field (``uint32``, enums), packed or not."""
    vals: list[int] = []
    for wt, val in entries:
        if wt == VARINT:
            vals.append(int(val))
        elif wt == LEN:
            pos = 0
            while pos < len(val):
                v, pos = read_varint(val, pos)
                vals.append(v)
        else:
            raise ValueError(f"varint field with wire type {wt}")
    return np.asarray(vals, dtype=np.int64)


def _scalar_varint(msg: dict, num: int, default: int = 0) -> int:
    entries = msg.get(num)
    return int(repeated_varints(entries)[-1]) if entries else default


def _scalar_float(msg: dict, num: int, default: float = 0.0) -> float:
    entries = msg.get(num)
    return float(repeated_floats(entries)[-1]) if entries else default


@dataclass(frozen=True)
class CanonicalMesh:
    """The canonical face mesh (read-only arrays).

    Attributes
    ----------
    vertices : ndarray, shape (468, 3), float32
        Vertex positions in centimetres (x right, y up, z towards the viewer).
    uv : ndarray, shape (468, 2), float32
        Texture coordinates in [0, 1].
    triangles : ndarray, shape (898, 3), int32
        Vertex indices of each triangle.
    procrustes_ids : ndarray, shape (k,), int32
        Landmark indices of the rigid points used for pose normalisation.
    procrustes_weights : ndarray, shape (k,), float32
        Their weights (positive).
    """

    vertices: np.ndarray
    uv: np.ndarray
    triangles: np.ndarray
    procrustes_ids: np.ndarray
    procrustes_weights: np.ndarray

    @property
    def n_vertices(self) -> int:
        """Number of vertices (468)."""
        return int(self.vertices.shape[0])


def parse_geometry_metadata(buf: bytes) -> CanonicalMesh:
    """Decode a serialised ``GeometryPipelineMetadata`` into a :class:`CanonicalMesh`.

    Raises
    ------
    ValueError
        If the message is malformed or not a triangle mesh of (x, y, z, u, v) vertices.
    """
    top = parse_message(buf)
    if 1 not in top:
        raise ValueError("metadata has no canonical_mesh")
    mesh = parse_message(top[1][-1][1])
    if _scalar_varint(mesh, 1) != 0 or _scalar_varint(mesh, 2) != 0:
        raise ValueError("canonical mesh is not a VERTEX_PT triangle mesh")
    vbuf = repeated_floats(mesh.get(3, []))
    ibuf = repeated_varints(mesh.get(4, []))
    if vbuf.size == 0 or vbuf.size % 5 or ibuf.size == 0 or ibuf.size % 3:
        raise ValueError(f"canonical mesh buffers have {vbuf.size} floats and {ibuf.size} indices")
    vert = vbuf.reshape(-1, 5)
    tris = ibuf.reshape(-1, 3)
    if tris.max() >= len(vert):
        raise ValueError("canonical mesh index out of range")
    ids, weights = [], []
    for wt, sub in top.get(2, []):
        if wt != LEN:
            raise ValueError("procrustes_landmark_basis entry is not a message")
        ref = parse_message(sub)
        ids.append(_scalar_varint(ref, 1))
        weights.append(_scalar_float(ref, 2))
    return CanonicalMesh(
        vertices=readonly(vert[:, :3].astype(np.float32)),
        uv=readonly(vert[:, 3:5].astype(np.float32)),
        triangles=readonly(tris.astype(np.int32)),
        procrustes_ids=readonly(np.asarray(ids, dtype=np.int32)),
        procrustes_weights=readonly(np.asarray(weights, dtype=np.float32)),
    )


@functools.lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int) -> CanonicalMesh:
    try:
        with zipfile.ZipFile(path) as zf:
            buf = zf.read(METADATA_MEMBER)
    except (OSError, KeyError, zipfile.BadZipFile) as exc:
        raise ModelError(f"{path} holds no readable {METADATA_MEMBER} ({exc}).") from None
    try:
        mesh = parse_geometry_metadata(buf)
    except ValueError as exc:
        raise ModelError(f"{path}: the canonical face mesh is damaged ({exc}).") from None
    if mesh.n_vertices != N_VERTICES:
        raise ModelError(f"{path}: canonical mesh has {mesh.n_vertices} vertices, expected {N_VERTICES}.")
    return mesh


def canonical_mesh(model_path: str | Path | None = None) -> CanonicalMesh:
    """Read the canonical mesh from a FaceLandmarker bundle (cached per file).

    Parameters
    ----------
    model_path : path, optional
        The ``.task`` bundle; by default the one found by
        :func:`vdub_studio.capture.models.face_landmarker_path`.

    Returns
    -------
    CanonicalMesh
        468 vertices (cm), their UVs, 898 triangles and the Procrustes basis.
    """
    if model_path is None:
        from vdub_studio.capture.models import face_landmarker_path

        model_path = face_landmarker_path()
    p = Path(model_path).resolve()
    try:
        mtime = p.stat().st_mtime_ns
    except OSError:
        raise ModelError(f"face model {model_path} does not exist.") from None
    return _load(str(p), mtime)
