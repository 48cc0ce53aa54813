"""Light probes: layouts, conversions, fisheye stitching, mirror balls.

Modules (import what you need; nothing heavy is imported here):

- :mod:`.layouts` — direction ↔ pixel for lat-long, cube (GL faces), angular map, mirror ball,
  and the cube file layouts (crosses, OpenEXR strip, six faces); exact solid angles.
- :mod:`.convert` — ``convert_probe(image, src, dst, size, rotation)``, ``to_latlong``,
  ``to_cube``, ``sample_probe``, ``probe_power``, ``solid_angles`` (area-correct, power-conserving).
- :mod:`.io` — ``read_probe(path, layout=None) -> (image, layout)`` with layout detection,
  ``write_probe(path, image, layout)``.
- :mod:`.rotation` — yaw / pitch / roll conventions.
- :mod:`.fisheye` — two 180°+ fisheyes or a dual-fisheye frame → lat-long
  (``stitch_fisheyes``, ``stitch_dual_fisheye``, ``detect_circle``, ``render_fisheye``).
- :mod:`.fisheye_hdr` — exposure sets merged per lens (one response curve), then stitched.
- :mod:`.mirrorball` — one mirror-ball view with its blind spot, or two views 90° apart.
"""

__all__: list[str] = []
