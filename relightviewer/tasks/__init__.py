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

import importlib

#: Each public name → the task module that defines it.  A name is imported on first use
#: (PEP 562), so ``from relightviewer.tasks.merge import ...`` loads only the merge task.
_MODULES = {
    "convert": ("ConvertOptions", "ConvertTaskResult", "run_convert"),
    "diffuse": ("DiffuseOptions", "DiffuseTaskResult", "run_diffuse"),
    "merge": ("MergeOptions", "MergeTaskResult", "ResponseOptions", "ResponseTaskResult", "run_merge",
              "run_response"),
    "reflectance": ("ReflectanceOptions", "ReflectanceTaskResult", "run_reflectance"),
    "stitch": ("StitchOptions", "StitchTaskResult", "run_stitch"),
    "tonemap": ("TonemapOptions", "TonemapTaskResult", "run_tonemap"),
}
_WHERE = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'relightviewer.tasks' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"relightviewer.tasks.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted([*globals(), *_WHERE])


__all__ = [
    "ConvertOptions", "ConvertTaskResult", "run_convert",
    "DiffuseOptions", "DiffuseTaskResult", "run_diffuse",
    "MergeOptions", "MergeTaskResult", "ResponseOptions", "ResponseTaskResult", "run_merge", "run_response",
    "ReflectanceOptions", "ReflectanceTaskResult", "run_reflectance",
    "StitchOptions", "StitchTaskResult", "run_stitch",
    "TonemapOptions", "TonemapTaskResult", "run_tonemap",
]  # fmt: skip
