"""``vdub-studio export-mesh`` on a project analysed by the real pipeline (GRID pair)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.cli.main import main
from vdub_studio.pipeline.exports import LIVELINK_SHAPES

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def analysed(testdata, tmp_path_factory):
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import analyse

    folder = tmp_path_factory.mktemp("mesh") / "grid.vdub"
    proj = Project.create(folder, require(testdata / "video" / "grid_bbaf2n.mpg"),
                          require(testdata / "video" / "grid_pwij3p.mpg"), script="place white in j three please")
    res = analyse(proj)
    return folder, res["motion"]


def test_glb_holds_the_blendshape_model_and_the_frames(analysed, tmp_path, capsys):
    import pygltflib
    import trimesh

    folder, motion = analysed
    out = tmp_path / "actor.glb"
    assert main(["export-mesh", str(folder), "-o", str(out), "--frames", "10:30", "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"

    scene = trimesh.load(out, process=False)
    frames = sorted(n for n in scene.geometry if n.startswith("frame_"))
    assert frames == [f"frame_{t:05d}" for t in range(10, 30)]
    model = scene.geometry["actor_blendshapes"]
    assert model.metadata["targetNames"] == list(LIVELINK_SHAPES) and len(LIVELINK_SHAPES) == 52
    assert all(len(scene.geometry[n].vertices) == 468 for n in frames + ["actor_blendshapes"])
    # the frame meshes are the synthesised meshes, in metres
    np.testing.assert_allclose(scene.geometry["frame_00020"].vertices,
                               motion.synthesised_geometry(slice(20, 21))[0] * 0.01, atol=1e-6)

    # the morph targets themselves are the model's shapes, under their names (glTF read back as glTF)
    gltf = pygltflib.GLTF2().load(str(out))
    prim = gltf.meshes[0].primitives[0]
    assert len(prim.targets) == 52 and gltf.meshes[0].extras["targetNames"][17] == "jawOpen"
    acc = gltf.accessors[prim.targets[17]["POSITION"]]
    view = gltf.bufferViews[acc.bufferView]
    blob = gltf.binary_blob()
    jaw = np.frombuffer(blob[view.byteOffset:view.byteOffset + view.byteLength], np.float32).reshape(468, 3)
    m = motion.target_model
    np.testing.assert_allclose(jaw, m.shapes[m.names.index("jawOpen")] * 0.01, atol=1e-6)
    tongue = gltf.accessors[prim.targets[51]["POSITION"]]
    assert tongue.max == [0.0, 0.0, 0.0] and tongue.min == [0.0, 0.0, 0.0]     # not tracked
    assert len(gltf.animations) == 1 and gltf.animations[0].channels[0].target.path == "weights"


def test_obj_and_ply(analysed, tmp_path):
    import trimesh

    folder, _ = analysed
    obj = tmp_path / "actor.obj"
    assert main(["export-mesh", str(folder), "-o", str(obj), "--frames", "0:5", "--quiet"]) == 0
    # trimesh reads an OBJ as one mesh; Blender's importer splits it at the object names
    names = [line[2:].strip() for line in obj.read_text().splitlines() if line.startswith("o ")]
    assert names == ["actor_neutral", *(f"target_{n}" for n in LIVELINK_SHAPES), *(f"frame_{t:05d}" for t in range(5))]
    assert len(trimesh.load(obj, process=False).vertices) == 468 * len(names)
    ply = tmp_path / "frame.ply"
    assert main(["export-mesh", str(folder), "-o", str(ply), "--frames", "7:8", "--quiet"]) == 0
    assert len(trimesh.load(ply, process=False).vertices) == 468


@pytest.mark.parametrize("argv, words", [
    (["-o", "{tmp}/a.fbx"], "format"),
    (["-o", "{tmp}/a.glb", "--frames", "70:90"], "outside"),
    (["-o", "{tmp}/a.glb", "--frames", "x"], "--frames"),
    (["-o", "{tmp}/a.ply"], "one mesh"),
])
def test_bad_requests_say_one_sentence_and_leave_nothing(analysed, tmp_path, capsys, argv, words):
    folder, _ = analysed
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main(["export-mesh", str(folder), *argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_replaced_only_when_asked(analysed, tmp_path, capsys):
    folder, _ = analysed
    out = tmp_path / "mine.ply"
    out.write_text("the user's own file")
    assert main(["export-mesh", str(folder), "-o", str(out), "--frames", "3:4", "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == "the user's own file"
    assert main(["export-mesh", str(folder), "-o", str(out), "--frames", "3:4", "--overwrite", "--quiet"]) == 0
    assert out.read_bytes().startswith(b"ply")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.ply"]     # no temporary file left


def test_a_project_not_analysed_is_refused(testdata, tmp_path, capsys):
    from vdub_studio.core.project import Project

    folder = tmp_path / "fresh.vdub"
    Project.create(folder, require(testdata / "video" / "grid_bbaf2n.mpg"), require(testdata / "video" / "grid_pwij3p.mpg"))
    assert main(["export-mesh", str(folder), "-o", str(tmp_path / "a.glb"), "--quiet"]) == 2
    assert "not analysed" in capsys.readouterr().err
    assert not (tmp_path / "a.glb").exists()
