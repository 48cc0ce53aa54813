"""``relightviewer probe VERB ...``: light-probe tools.

Each verb lives in ``relightviewer/commands/probe_<verb>.py`` with the same protocol as a
top-level command (``HELP``, ``DESCRIPTION``, ``add_arguments``, ``run``); a verb is listed
only when its module exists.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util

HELP = "light probes: convert layouts, stitch fisheyes, diffuse/glossy probes, blends"
DESCRIPTION = """\
Light-probe tools.  Layouts: latlong (equirectangular 2:1), angular (Debevec light probe),
mirrorball, cross-h, cross-v (HDR Shop), strip (OpenEXR cube envmap), faces (six files).
Run `relightviewer probe VERB --help` for each verb.
"""

#: Verbs in the order ``--help`` lists them.
VERBS = ("convert", "stitch", "mirrorball", "diffuse", "glossy", "sun", "blend")


def _verbs() -> list[str]:
    return [v for v in VERBS if importlib.util.find_spec(f"relightviewer.commands.probe_{v}") is not None]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="probe_verb", metavar="VERB")
    for verb in _verbs():
        module = importlib.import_module(f"relightviewer.commands.probe_{verb}")
        p = sub.add_parser(
            verb,
            help=module.HELP,
            description=getattr(module, "DESCRIPTION", module.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(p)
        p.set_defaults(_probe_run=module.run, _leaf_parser=p, _flags=getattr(module, "FLAGS", {}))
    parser.set_defaults(_probe_parser=parser)


def run(args) -> int:
    if not getattr(args, "probe_verb", None):
        args._probe_parser.print_help()
        return 0
    return int(args._probe_run(args) or 0)
