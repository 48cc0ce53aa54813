"""relightviewer: relight a 3D model of a real building with captured HDR light.

The offline modules (:mod:`relightviewer.imageio`, ``hdr``, ``probe``, ``diffuse``,
``intrinsic``, ``synth``) are pure numpy/scipy libraries; only ``render`` and ``gui``
import OpenGL and ImGui packages.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
