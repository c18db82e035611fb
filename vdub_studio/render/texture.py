"""Texture space of the face mesh: unwrap a frame into UV space, and render it back.

The canonical mesh's UVs define a square texture of ``size x size`` texels. Texel
``(row, col)`` has its centre at ``u = (col + 0.5) / size, v = (row + 0.5) / size``
(``v`` grows downwards, as in the FaceLandmarker bundle's UVs, so the face
appears upright). Which triangle covers each texel, and with which barycentric
weights, never changes: it is computed once in :meth:`TextureSpace.build`.
Unwrapping a frame is then a single ``cv2.remap`` whose maps are the texels'
positions in the frame, and rendering a texture into a frame is a single
``cv2.remap`` whose maps are the rasterised texel coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vdub_studio.core.arrays import readonly

from vdub_studio.render.raster import RasterBuffers, rasterise

__all__ = ["TextureSpace", "unwrap", "render_texture", "facing_triangles", "face_crop"]


@dataclass(frozen=True)
class TextureSpace:
    """Fixed texel -> surface assignment of a mesh's UV layout.

    Attributes
    ----------
    size : int
        Texture side in texels.
    uv : ndarray, shape (v, 2), float32
        Per-vertex UVs in [0, 1].
    triangles : ndarray, shape (t, 3), int32
        The mesh triangles.
    triangle : ndarray, shape (size, size), int32
        Triangle covering each texel, -1 outside the layout.
    barycentric : ndarray, shape (size, size, 3), float32
        Barycentric weights of each texel centre in its triangle.
    mask : ndarray, shape (size, size), bool
        Texels inside the layout.
    texel_index : ndarray, shape (n,), int64
        Flat indices of the covered texels (row-major).
    corners : ndarray, shape (3, n), int32
        Vertex ids of each covered texel's triangle.
    weights : ndarray, shape (3, n), float32
        Barycentric weights of each covered texel.
    """

    size: int
    uv: np.ndarray
    triangles: np.ndarray
    triangle: np.ndarray
    barycentric: np.ndarray
    mask: np.ndarray
    texel_index: np.ndarray
    corners: np.ndarray
    weights: np.ndarray

    @classmethod
    def build(cls, mesh_uv: np.ndarray, triangles: np.ndarray, *, size: int = 256) -> "TextureSpace":
        """Rasterise the UV layout once.

        Parameters
        ----------
        mesh_uv : ndarray, shape (v, 2)
            Per-vertex texture coordinates in [0, 1] (``v`` downwards).
        triangles : ndarray, shape (t, 3), int
            Vertex indices per triangle.
        size : int, default 256
            Side of the square texture.

        Returns
        -------
        TextureSpace

        Examples
        --------
        >>> import numpy as np
        >>> uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
        >>> ts = TextureSpace.build(uv, np.array([[0, 1, 2], [1, 3, 2]]), size=8)
        >>> bool(ts.mask.all())
        True
        """
        uv = np.asarray(mesh_uv, dtype=np.float32)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise ValueError(f"mesh_uv must have shape (v, 2), got {uv.shape}")
        if not np.all(np.isfinite(uv)):
            raise ValueError("mesh_uv holds NaN or infinite values")
        size = int(size)
        if size < 2:
            raise ValueError(f"texture size must be at least 2 texels, got {size}")
        tris = np.asarray(triangles)
        r = rasterise(texel_coords(uv, size), tris, width=size, height=size)
        idx = np.flatnonzero(r.mask)
        tri = r.triangle.ravel()[idx]
        t32 = tris.astype(np.int32)
        corners = t32[tri].T
        weights = r.barycentric.reshape(-1, 3)[idx].T
        return cls(
            size=size,
            uv=readonly(uv),
            triangles=readonly(t32),
            triangle=readonly(r.triangle),
            barycentric=readonly(r.barycentric),
            mask=readonly(r.mask),
            texel_index=readonly(idx),
            corners=readonly(corners),
            weights=readonly(np.ascontiguousarray(weights, dtype=np.float32)),
        )

    @property
    def texel_coords(self) -> np.ndarray:
        """Per-vertex positions in texel pixel coordinates, shape (v, 2)."""
        return texel_coords(self.uv, self.size)

    def texels_in(self, box: tuple[int, int, int, int] | None):
        """The covered texels inside a texel box (cached per box).

        Parameters
        ----------
        box : (x0, y0, x1, y1) or None
            Half-open texel box; None: the whole texture.

        Returns
        -------
        shape : (int, int)
            ``(height, width)`` of the box.
        index : ndarray, shape (m,), int64
            Flat indices of the texels inside the box, row-major in the box.
        corners, weights : ndarray, shape (3, m)
            Their triangle corners and barycentric weights (as :attr:`corners`, :attr:`weights`).
        """
        if box is None:
            return (self.size, self.size), self.texel_index, self.corners, self.weights
        key = tuple(int(b) for b in box)
        cache = self.__dict__.setdefault("_box_cache", {})
        hit = cache.get(key)
        if hit is None:
            x0, y0, x1, y1 = key
            if not (0 <= x0 < x1 <= self.size and 0 <= y0 < y1 <= self.size):
                raise ValueError(f"box {key} is not inside the {self.size} x {self.size} texture")
            rows, cols = self.texel_index // self.size, self.texel_index % self.size
            sel = np.flatnonzero((rows >= y0) & (rows < y1) & (cols >= x0) & (cols < x1))
            index = (rows[sel] - y0) * (x1 - x0) + (cols[sel] - x0)
            hit = ((y1 - y0, x1 - x0), readonly(index), readonly(np.ascontiguousarray(self.corners[:, sel])),
                   readonly(np.ascontiguousarray(self.weights[:, sel])))
            if len(cache) >= 8:
                cache.clear()
            cache[key] = hit
        return hit

    def sample(self, per_vertex: np.ndarray, *, fill: float = 0.0,
               box: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """Interpolate per-vertex values at every texel.

        Parameters
        ----------
        per_vertex : ndarray, shape (v,) or (v, k)
            Values at the mesh vertices (positions, normals, ...).
        fill : float, default 0
            Value of texels outside the layout.
        box : (x0, y0, x1, y1), optional
            Sample only this texel box (the same values as the box of the whole texture).

        Returns
        -------
        ndarray, shape (size, size, k) float32 (or (size, size) for 1-D input; the box's shape with ``box``)
        """
        a = np.asarray(per_vertex, dtype=np.float32)
        squeeze = a.ndim == 1
        if squeeze:
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] != len(self.uv):
            raise ValueError(f"per_vertex must have {len(self.uv)} rows, got shape {np.shape(per_vertex)}")
        (bh, bw), index, c, w = self.texels_in(box)
        out = np.full((bh * bw, a.shape[1]), fill, dtype=np.float32)
        for k in range(a.shape[1]):
            col = np.ascontiguousarray(a[:, k])
            out[index, k] = col[c[0]] * w[0] + col[c[1]] * w[1] + col[c[2]] * w[2]
        out = out.reshape(bh, bw, a.shape[1])
        return out[..., 0] if squeeze else out


def _box_triangles(ts: TextureSpace, box, index: np.ndarray) -> np.ndarray:
    """Triangle of each covered texel of a box (in :meth:`TextureSpace.texels_in` order)."""
    x0, y0, x1, y1 = (int(b) for b in box)
    return ts.triangle[y0:y1, x0:x1].ravel()[index]


def texel_coords(uv: np.ndarray, size: int) -> np.ndarray:
    """UVs in [0, 1] -> texel pixel coordinates (centre convention of ``cv2.remap``)."""
    return (np.asarray(uv, dtype=np.float64) * size - 0.5).astype(np.float32)


def facing_triangles(vertices_px: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Triangles that face the camera in a projected mesh.

    The front side is the winding of the larger part of the projected area, which
    holds for any face seen from the front to a three-quarter view.

    Parameters
    ----------
    vertices_px : ndarray, shape (v, 2+)
        Projected vertex positions in pixels.
    triangles : ndarray, shape (t, 3), int

    Returns
    -------
    ndarray, shape (t,), bool
    """
    p = np.asarray(vertices_px, dtype=np.float64)[:, :2]
    t = np.asarray(triangles)
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    front = 1.0 if area2.sum() >= 0 else -1.0
    return area2 * front > 0


def _depth_slope(v: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per-triangle magnitude of the screen-space depth gradient (depth units per pixel)."""
    p = np.asarray(v, dtype=np.float64)
    a, b, c = p[triangles[:, 0]], p[triangles[:, 1]], p[triangles[:, 2]]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    safe = np.where(np.abs(det) > 1e-9, det, np.inf)
    gx = (e1[:, 2] * e2[:, 1] - e2[:, 2] * e1[:, 1]) / safe
    gy = (e2[:, 2] * e1[:, 0] - e1[:, 2] * e2[:, 0]) / safe
    return np.minimum(np.hypot(gx, gy), 1e3)


def _check_frame(frame: np.ndarray) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim not in (2, 3) or f.shape[0] < 1 or f.shape[1] < 1:
        raise ValueError(f"frame must be an (h, w) or (h, w, c) image, got shape {f.shape}")
    return f


def face_crop(frame: np.ndarray, vertices_px: np.ndarray, *, margin: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The part of a frame a projected mesh covers (grown by ``margin``), and the mesh in its pixels.

    Unwrapping or rasterising the crop gives the texels of the whole frame
    (bilinear sampling reads at most one pixel beyond the mesh), at a cost
    that follows the face, not the frame.

    Parameters
    ----------
    frame : ndarray, shape (h, w, ...)
    vertices_px : ndarray, shape (v, 2) or (v, 3)
        Finite pixel positions.
    margin : int, default 3

    Returns
    -------
    crop : ndarray
        A view of ``frame``.
    vertices : ndarray, float32
        ``vertices_px`` shifted to the crop (depth unchanged).

    Examples
    --------
    >>> crop, v = face_crop(np.zeros((100, 200, 3), np.uint8), np.array([[50.5, 20.0], [80.0, 40.2]]), margin=2)
    >>> crop.shape, v[0].tolist()
    ((26, 35, 3), [2.5, 2.0])
    """
    v = np.asarray(vertices_px, np.float32)
    h, w = frame.shape[:2]
    x0 = max(int(np.floor(v[:, 0].min())) - margin, 0)
    y0 = max(int(np.floor(v[:, 1].min())) - margin, 0)
    x1 = min(int(np.ceil(v[:, 0].max())) + margin + 1, w)
    y1 = min(int(np.ceil(v[:, 1].max())) + margin + 1, h)
    shift = np.zeros(v.shape[1], np.float32)
    shift[:2] = (x0, y0)
    return frame[y0:y1, x0:x1], v - shift


def unwrap(
    frame: np.ndarray,
    vertices_px: np.ndarray,
    texture_space: TextureSpace,
    *,
    raster: RasterBuffers | None = None,
    depth_tolerance: float = 2.0,
    box: tuple[int, int, int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a frame into texture space (one ``cv2.remap``).

    Parameters
    ----------
    frame : ndarray, shape (h, w, c) or (h, w)
        The decoded frame (uint8 or float).
    vertices_px : ndarray, shape (v, 3) or (v, 2)
        The mesh projected into this frame, in pixels (depth: smaller is nearer).
    texture_space : TextureSpace
        Built from the same mesh topology.
    raster : RasterBuffers, optional
        The same projected mesh rasterised into the frame; when given, texels
        hidden behind nearer parts of the mesh are marked invalid.
    depth_tolerance : float, default 2.0
        Depth slack (pixel units) of that visibility test, to which the depth
        change of the texel's triangle over 0.75 px is added.
    box : (x0, y0, x1, y1), optional
        Unwrap only this texel box: the same texels as the box of the whole
        unwrap, for a fraction of the work.

    Returns
    -------
    texture : ndarray, shape (size, size, c) float32 (the box's shape with ``box``)
        The frame's colours per texel; uint8 frames are scaled to [0, 1].
    valid : ndarray, shape (size, size), bool
        Texels in the layout, inside the frame, on a triangle facing the camera
        (and visible, when ``raster`` is given).
    """
    f = _check_frame(frame)
    ts = texture_space
    v = np.asarray(vertices_px, dtype=np.float32)
    if v.ndim != 2 or v.shape[0] != len(ts.uv) or v.shape[1] < 2:
        raise ValueError(f"vertices_px must have shape ({len(ts.uv)}, 3), got {v.shape}")
    h, w = f.shape[:2]
    shape, index, c, wt = ts.texels_in(box)
    n = shape[0] * shape[1]
    x, y = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
    tx = x[c[0]] * wt[0] + x[c[1]] * wt[1] + x[c[2]] * wt[2]
    ty = y[c[0]] * wt[0] + y[c[1]] * wt[1] + y[c[2]] * wt[2]
    map_x = np.full(n, -1e4, dtype=np.float32)
    map_y = np.full(n, -1e4, dtype=np.float32)
    map_x[index] = tx
    map_y[index] = ty
    tex = cv2.remap(f, map_x.reshape(shape), map_y.reshape(shape), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    tex = tex.astype(np.float32)
    if f.dtype == np.uint8:
        tex *= 1.0 / 255.0
    if tex.ndim == 2:
        tex = tex[..., None]

    ok = (tx >= 0) & (tx <= w - 1) & (ty >= 0) & (ty <= h - 1)
    tri = ts.triangle.ravel()[ts.texel_index] if box is None else _box_triangles(ts, box, index)
    ok &= facing_triangles(v, ts.triangles)[tri]
    if raster is not None:
        if raster.shape != (h, w):
            raise ValueError(f"raster is {raster.shape}, frame is {(h, w)}")
        if v.shape[1] < 3:
            raise ValueError("vertices_px needs a depth column for the visibility test")
        z = np.ascontiguousarray(v[:, 2])
        tz = z[c[0]] * wt[0] + z[c[1]] * wt[1] + z[c[2]] * wt[2]
        col = np.clip(np.rint(tx), 0, w - 1).astype(np.int64)
        row = np.clip(np.rint(ty), 0, h - 1).astype(np.int64)
        # the depth buffer is read at the nearest pixel centre, up to 0.71 px away:
        # on steep triangles allow for the depth change over that distance
        slack = depth_tolerance + 0.75 * _depth_slope(v, ts.triangles)[tri]
        ok &= tz <= raster.depth[row, col] + slack
    valid = np.zeros(n, dtype=bool)
    valid[index] = ok
    valid = valid.reshape(shape)
    tex[~valid] = 0.0
    return tex, valid


def render_texture(
    texture: np.ndarray,
    raster: RasterBuffers,
    *,
    uv_channels: tuple[int, int] = (0, 1),
) -> np.ndarray:
    """Render a UV texture into the frame through a raster's texel-coordinate buffer.

    Parameters
    ----------
    texture : ndarray, shape (size, size, c) or (size, size)
        A texture in the layout of a :class:`TextureSpace`.
    raster : RasterBuffers
        The mesh rasterised with ``attributes`` whose channels ``uv_channels``
        are :attr:`TextureSpace.texel_coords` (per vertex).
    uv_channels : (int, int), default (0, 1)
        Which attribute channels hold the texel x and y coordinates.

    Returns
    -------
    ndarray, shape (h, w, c) float32
        The texture seen through the mesh; 0 where no triangle covers the pixel.
    """
    tex = np.asarray(texture)
    if tex.ndim == 2:
        tex = tex[..., None]
    if tex.ndim != 3:
        raise ValueError(f"texture must be (size, size, c), got shape {np.shape(texture)}")
    if raster.attributes is None or raster.attributes.shape[2] <= max(uv_channels):
        raise ValueError("raster has no texel-coordinate attributes; rasterise with attributes=texel_coords")
    h, w = raster.shape
    out = np.zeros((h, w, tex.shape[2]), dtype=np.float32)
    x0, y0, x1, y1 = raster.bbox
    if x1 <= x0:
        return out
    box = np.s_[y0:y1, x0:x1]
    mx = np.ascontiguousarray(raster.attributes[box + (uv_channels[0],)])
    my = np.ascontiguousarray(raster.attributes[box + (uv_channels[1],)])
    src = tex.astype(np.float32, copy=False)
    patch = cv2.remap(src, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if patch.ndim == 2:
        patch = patch[..., None]
    patch[~raster.mask[box]] = 0.0
    out[box] = patch
    return out
