"""Appearance, rendering and composite (docs/method.md section 6).

Modules
-------
- :mod:`~vdub_studio.render.raster`: vectorised NumPy rasteriser (triangle ids,
  barycentrics, depth, attribute buffers).
- :mod:`~vdub_studio.render.texture`: texture space of the mesh UVs; unwrap a
  frame into it and render a texture back, each one ``cv2.remap``.
- :mod:`~vdub_studio.render.lighting`: normals, subdivision, SH lighting,
  streamed albedo/lighting estimation by alternating least squares.
- :mod:`~vdub_studio.render.jaw`: jaw-silhouette warp field.
- :mod:`~vdub_studio.render.composite`: feathered blend, bit-identical outside
  the change region.
- :mod:`~vdub_studio.render.mouth`: the per-frame render-mouth stage.
- :mod:`~vdub_studio.render.seam`: the anti-aliased inner-lip seam between the
  rendered lips and the mouth interior.
- :mod:`~vdub_studio.render.detail`: the detail window (one temporal kernel) and
  the retrieved frames' appearance and geometric detail.
- :mod:`~vdub_studio.render.shot`: appearance estimation of a shot.

Frames are drawn by :class:`~vdub_studio.pipeline.appearance.ShotRenderer`
through these per-frame functions, with the frame's pixels injected
(:func:`~vdub_studio.render.mouth.render_mouth_patch` reads only the box it works
in); there is no second rendering path.
"""
