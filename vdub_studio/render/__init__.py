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
- :mod:`~vdub_studio.render.shot`: appearance estimation and streamed rendering
  of a whole shot.
"""
