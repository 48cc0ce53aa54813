"""The task layer: each offline pipeline once, shared by the command line and the GUI.

A task is an options dataclass that checks itself when it is made and a ``run_<task>(options,
progress=None)`` function that reads the inputs, calls the core modules, writes the outputs the
options name and returns the result arrays and metadata.  The front ends only translate:

* ``relightviewer/commands/*.py`` parse ``argparse`` arguments into options, run the task and
  print a report;
* ``relightviewer/gui/tools.py`` parses dialog fields into options, runs the task as a
  background job and loads the result into the scene.

Options hold typed values (paths, numbers, tuples, choices as strings), never command-line text:
text is parsed by :mod:`relightviewer.tasks.parsing`.  Their errors are
:class:`~relightviewer.errors.OptionError`\\ s worded without any front end's syntax; the CLI
prints them with its flag (``--size 0: must be ...``) and the GUI with its field label.

Tasks import the heavy core modules (scipy, OpenCV) only when they run, so importing this
package keeps ``relightviewer --help`` fast.

=================  ================================  ============================================
task               command line                      GUI (Tools menu)
=================  ================================  ============================================
:mod:`.merge`      ``hdr response``, ``hdr merge``   Merge exposures
:mod:`.tonemap`    ``hdr tonemap``                   (none yet)
:mod:`.stitch`     ``probe stitch``                  Stitch fisheye
:mod:`.convert`    ``probe convert``                 Convert probe
:mod:`.diffuse`    ``probe diffuse``                 Compute diffuse probe
:mod:`.reflectance` ``reflectance``                  Compute reflectance map
=================  ================================  ============================================
"""

from __future__ import annotations

from relightviewer.tasks.convert import ConvertOptions, ConvertTaskResult, run_convert
from relightviewer.tasks.diffuse import DiffuseOptions, DiffuseTaskResult, run_diffuse
from relightviewer.tasks.merge import (
    MergeOptions,
    MergeTaskResult,
    ResponseOptions,
    ResponseTaskResult,
    run_merge,
    run_response,
)
from relightviewer.tasks.reflectance import ReflectanceOptions, ReflectanceTaskResult, run_reflectance
from relightviewer.tasks.stitch import StitchOptions, StitchTaskResult, run_stitch
from relightviewer.tasks.tonemap import TonemapOptions, TonemapTaskResult, run_tonemap

__all__ = [
    "ConvertOptions", "ConvertTaskResult", "run_convert",
    "DiffuseOptions", "DiffuseTaskResult", "run_diffuse",
    "MergeOptions", "MergeTaskResult", "ResponseOptions", "ResponseTaskResult", "run_merge", "run_response",
    "ReflectanceOptions", "ReflectanceTaskResult", "run_reflectance",
    "StitchOptions", "StitchTaskResult", "run_stitch",
    "TonemapOptions", "TonemapTaskResult", "run_tonemap",
]  # fmt: skip
