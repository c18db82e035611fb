import struct
import zipfile

import numpy as np
import pytest

from vdub_studio.capture.canonical import (
    METADATA_MEMBER, canonical_mesh, iter_fields, parse_geometry_metadata, parse_message,
    read_varint, repeated_floats, repeated_varints,
)
from vdub_studio.core.errors import ModelError


def varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        out.append(b | (0x80 if v else 0))
        if not v:
            return bytes(out)


def key(num: int, wt: int) -> bytes:
    return varint(num << 3 | wt)


def ld(num: int, payload: bytes) -> bytes:
    return key(num, 2) + varint(len(payload)) + payload


def tiny_metadata(packed: bool = True) -> bytes:
    verts = [0.0, 1.0, 2.0, 0.1, 0.2,  -1.0, 0.5, 3.0, 0.3, 0.4,  2.0, -2.0, 1.0, 0.9, 1.0]
    if packed:
        vb = ld(3, struct.pack("<15f", *verts))
        ib = ld(4, b"".join(varint(i) for i in (0, 1, 2)))
    else:
        vb = b"".join(key(3, 5) + struct.pack("<f", v) for v in verts)
        ib = b"".join(key(4, 0) + varint(i) for i in (0, 1, 2))
    mesh = key(1, 0) + varint(0) + key(2, 0) + varint(0) + vb + ib
    refs = b"".join(ld(2, key(1, 0) + varint(i) + key(2, 5) + struct.pack("<f", w))
                    for i, w in ((2, 0.25), (300, 0.75)))
    unknown = ld(3, b"\x08\x01")  # input_source, ignored
    return ld(1, mesh) + refs + unknown


def test_varint_and_fields():
    assert read_varint(varint(300), 0) == (300, 2)
    assert read_varint(varint(2**40 + 5), 0)[0] == 2**40 + 5
    msg = key(1, 0) + varint(150) + ld(2, b"hi") + key(3, 5) + struct.pack("<f", 1.5) + key(4, 1) + bytes(8)
    got = list(iter_fields(msg))
    assert got[0] == (1, 0, 150) and got[1] == (2, 2, b"hi")
    assert struct.unpack("<f", got[2][2])[0] == 1.5 and got[3][:2] == (4, 1)


def test_truncated_and_bad_wire_types_are_rejected():
    with pytest.raises(ValueError, match="truncated"):
        list(iter_fields(b"\x08"))
    with pytest.raises(ValueError, match="past the end"):
        list(iter_fields(ld(1, b"abc")[:-1]))
    with pytest.raises(ValueError, match="wire type"):
        list(iter_fields(key(1, 3)))


def test_repeated_fields_packed_and_unpacked():
    m = parse_message(ld(1, struct.pack("<2f", 1, 2)) + key(1, 5) + struct.pack("<f", 3))
    np.testing.assert_array_equal(repeated_floats(m[1]), [1, 2, 3])
    m = parse_message(ld(2, varint(1) + varint(500)) + key(2, 0) + varint(7))
    np.testing.assert_array_equal(repeated_varints(m[2]), [1, 500, 7])


@pytest.mark.parametrize("packed", [True, False])
def test_parse_tiny_metadata(packed):
    mesh = parse_geometry_metadata(tiny_metadata(packed))
    np.testing.assert_allclose(mesh.vertices, [[0, 1, 2], [-1, 0.5, 3], [2, -2, 1]])
    np.testing.assert_allclose(mesh.uv, [[0.1, 0.2], [0.3, 0.4], [0.9, 1.0]], rtol=1e-6)
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2]])
    np.testing.assert_array_equal(mesh.procrustes_ids, [2, 300])
    np.testing.assert_allclose(mesh.procrustes_weights, [0.25, 0.75])
    assert mesh.triangles.dtype == np.int32 and not mesh.vertices.flags.writeable


def test_bad_metadata_is_rejected():
    with pytest.raises(ValueError, match="canonical_mesh"):
        parse_geometry_metadata(ld(2, b""))
    bad_index = ld(1, ld(3, struct.pack("<5f", 0, 0, 0, 0, 0)) + ld(4, varint(0) + varint(1) + varint(2)))
    with pytest.raises(ValueError, match="out of range"):
        parse_geometry_metadata(bad_index)


def test_bundle_without_metadata_is_a_model_error(tmp_path):
    p = tmp_path / "x.task"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("other.tflite", b"")
    with pytest.raises(ModelError, match=METADATA_MEMBER):
        canonical_mesh(p)
    with pytest.raises(ModelError, match="does not exist"):
        canonical_mesh(tmp_path / "missing.task")


def test_real_bundle_mesh(model_path):
    mesh = canonical_mesh(model_path)
    assert mesh.vertices.shape == (468, 3) and mesh.vertices.dtype == np.float32
    assert mesh.uv.shape == (468, 2) and mesh.triangles.shape == (898, 3)
    assert mesh.uv.min() >= 0 and mesh.uv.max() <= 1
    assert mesh.triangles.min() >= 0 and mesh.triangles.max() < 468
    assert len(np.unique(mesh.triangles)) == 468  # every vertex is used
    assert len(mesh.procrustes_ids) == len(mesh.procrustes_weights) > 10
    assert (mesh.procrustes_weights > 0).all() and mesh.procrustes_ids.max() < 468
    # a face in centimetres: about 15 cm wide, symmetric about x = 0, eyes level
    width = np.ptp(mesh.vertices[:, 0])
    assert 12 < width < 20
    assert abs(mesh.vertices[:, 0].mean()) < 0.1
    assert mesh.vertices[4, 2] > mesh.vertices[[33, 263], 2].mean() + 2  # nose nearer the viewer
    assert mesh.vertices[10, 1] > mesh.vertices[152, 1]  # forehead above chin: y up
    assert canonical_mesh(model_path) is mesh  # cached per file
