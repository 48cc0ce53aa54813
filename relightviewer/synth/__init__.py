"""Procedural content with a known answer: the embedded default scene and its ground truth.

Modules
-------
:mod:`.sky`
    Preetham (1999) clear skies and the CIE overcast sky with a physical sun disc; lat-long probes.
:mod:`.building`
    The College-8-like residence hall: facades with recessed windows, doors, sills, a roof and a
    ground plane, written as OBJ.
:mod:`.textures`
    The hand-made wall texture assembled from tiles, the true (weathered) wall albedo, the
    aerial-photo-like ground, the roof, the site's paths and trees.
:mod:`.wallday`
    A relief ray-caster that renders a facade under any sky (sun shadows of sills, reveals and
    trees; sky visibility in the recesses), and a pinhole "photo" of it for rectification tests.
:mod:`.build`
    :func:`~relightviewer.synth.build.build_assets` — everything above plus the project's own HDR
    merge and reflectance estimation, written as ``assets/default_scene``
    (``relightviewer assets build``).
"""

__all__ = ["BUILD_STEPS"]

#: Steps of ``relightviewer assets build`` in order (here, not in :mod:`.build`, so that the
#: command line can list them without importing scipy).
BUILD_STEPS = ("meshes", "textures", "probes", "walls", "scene")
