"""The design card names pyrender for the face rasterisation: compare it with the project's own
rasteriser on the canonical mesh in a 512x512 frame (docs/architecture.md records the result).

Run with pyrender installed outside the project (it is not a dependency):
    pip install --target /tmp/prlib pyrender
    PYTHONPATH=/tmp/prlib:$PWD python scripts/pyrender_compare.py
"""
import os, time, sys
os.environ["PYOPENGL_PLATFORM"] = "egl"
import numpy as np
from vdub_studio.capture.canonical import canonical_mesh
from vdub_studio.render.raster import rasterise
m = canonical_mesh()
V = np.asarray(m.vertices, np.float64); T = np.asarray(m.triangles)
W = H = 512
# the face 250 px wide in the frame centre (x right, y down)
s = 250.0 / (V[:, 0].max() - V[:, 0].min())
px = np.c_[W / 2 + s * V[:, 0], H / 2 - s * V[:, 1], -s * V[:, 2]]
attr = np.c_[m.uv, np.random.default_rng(0).normal(size=(468, 3)), np.ones(468)].astype(np.float32)
rasterise(px, T, width=W, height=H, attributes=attr)
n = 50
t0 = time.perf_counter()
for _ in range(n):
    r = rasterise(px, T, width=W, height=H, attributes=attr)
own = (time.perf_counter() - t0) / n
print(f"own rasteriser: {own*1000:.2f} ms/frame, {int(r.mask.sum())} px covered, 6 float32 attributes")
import pyrender, trimesh
t0 = time.perf_counter()
tm = trimesh.Trimesh(V / 100.0, T, vertex_colors=np.c_[(m.uv * 255).astype(np.uint8), np.zeros((468, 1), np.uint8), np.full((468, 1), 255, np.uint8)], process=False)
mesh = pyrender.Mesh.from_trimesh(tm, smooth=True)
scene = pyrender.Scene(bg_color=[0, 0, 0, 0], ambient_light=[1.0, 1.0, 1.0])
scene.add(mesh)
cam = pyrender.OrthographicCamera(xmag=W / 2 / s / 100, ymag=H / 2 / s / 100)
scene.add(cam, pose=np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1.0], [0, 0, 0, 1]]))
try:
    rend = pyrender.OffscreenRenderer(W, H)
except Exception as exc:
    print("pyrender offscreen failed:", type(exc).__name__, exc); sys.exit()
print(f"pyrender context + scene set-up: {(time.perf_counter()-t0)*1000:.0f} ms")
flags = pyrender.RenderFlags.FLAT
col, dep = rend.render(scene, flags=flags)
t0 = time.perf_counter()
for _ in range(n):
    col, dep = rend.render(scene, flags=flags)
pr = (time.perf_counter() - t0) / n
print(f"pyrender (EGL): {pr*1000:.2f} ms/frame, colour {col.dtype} {col.shape}, depth {dep.dtype}, {int((dep > 0).sum())} px covered")
import OpenGL.GL as gl
print("GL renderer:", gl.glGetString(gl.GL_RENDERER).decode(), "| GL version:", gl.glGetString(gl.GL_VERSION).decode())
rend.delete()
