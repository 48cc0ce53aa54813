"""Command line front door: ``relightviewer [SUBCOMMAND] ...``.

Each subcommand lives in ``relightviewer/commands/<name>.py`` and provides ``HELP`` (one
line), ``DESCRIPTION`` (the ``--help`` text), ``add_arguments(parser)`` and ``run(args) -> int``.
A subcommand is listed only when its module exists, so ``--help`` never advertises work that
has not landed.  Command modules import their heavy packages (GL, ImGui, scipy) inside
``run`` so that ``--help`` and the offline commands start fast, and :func:`main` adds the
arguments of the one subcommand it runs only (:func:`build_parser` ``command``): starting
``relightviewer hdr merge`` imports no other command's argument tree (``render``'s needs numpy).
A command may also set ``_prepare`` (``parser.set_defaults(_prepare=fn)``): ``fn(args)`` runs
right after parsing, before the command's own imports, and returns a context manager that stays
open while the command runs (``hdr merge`` decodes its exposures in the background).

Commands are thin: they parse their arguments into a task's options
(:mod:`relightviewer.tasks`), run the task and report.  A task or core error about an option
(:class:`~relightviewer.errors.OptionError`) is printed with the command's own flag for it: the
flag whose ``dest`` is the option's name, or the one a command's ``FLAGS`` table names
(``{"corners": "--rectify"}``).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import signal
import sys
import warnings

from relightviewer import __version__
from relightviewer.errors import OptionError, RelightError

__all__ = ["main", "build_parser", "available_commands", "flag_names"]

#: Subcommands in the order ``--help`` lists them.
COMMAND_ORDER = ("view", "render", "hdr", "probe", "reflectance", "sky", "assets")

EPILOG = """\
examples:
  relightviewer                       open the viewer on the embedded default scene
  relightviewer hdr merge *.png --times list.txt -o radiance.hdr
  relightviewer probe convert probe.hdr --to cross-v -o probe_cross.exr
  relightviewer SUBCOMMAND --help     everything a subcommand can do
"""


def available_commands() -> list[str]:
    """Names of the subcommands whose modules are present."""
    return [
        name
        for name in COMMAND_ORDER
        if importlib.util.find_spec(f"relightviewer.commands.{name}") is not None
    ]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``relightviewer probe blend: error: ... (see ... --help)``
    instead of the usage block (the subcommands' parsers are of this class too)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser.

    ``command``: None builds every subcommand's arguments; a subcommand's name builds only its
    own (the others are choices by name only, their modules not imported); ``""`` builds none but
    lists every subcommand with its help line (the top-level ``--help``, ``--version`` and a
    mistyped subcommand).
    """
    parser = _Parser(
        prog="relightviewer",
        description=(
            "Relight a 3D model of a building with real, captured light: merge bracketed photos "
            "into HDR radiance maps, build and convert light probes, compute diffuse probes and "
            "reflectance maps, and view the relit model."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"relightviewer {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND")
    for name in available_commands():
        if command and command != name:  # only its name is needed: the parse goes to `command`
            sub.add_parser(name)
            continue
        module = importlib.import_module(f"relightviewer.commands.{name}")
        p = sub.add_parser(
            name,
            help=module.HELP,
            description=getattr(module, "DESCRIPTION", module.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        if command is None or command == name:
            module.add_arguments(p)
        p.set_defaults(_run=module.run, _leaf_parser=p, _flags=getattr(module, "FLAGS", {}))
    return parser


def flag_names(parser: argparse.ArgumentParser, extra: dict | None = None) -> dict[str, str]:
    """``{dest: flag}`` for the options of ``parser`` (the longest spelling, ``--output`` over
    ``-o``), updated with ``extra`` (a command's ``FLAGS``: options whose name is not a dest)."""
    names = {a.dest: max(a.option_strings, key=len) for a in parser._actions if a.option_strings}
    names.update(extra or {})
    return names


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit status (2 for user errors).

    Called as the program (``argv`` None: the ``relightviewer`` script, ``python -m relightviewer``),
    it freezes the garbage collector's objects on the way out (:func:`gc.freeze`): the interpreter's
    exit then skips a full collection over every object alive, numpy's and Pillow's modules
    included (~7 % of an ``hdr merge`` process on the 2-core VM).  A caller that passes ``argv``
    keeps its collector as it was.
    """
    try:
        return _main(sys.argv[1:] if argv is None else argv)
    finally:
        if argv is None:
            import gc

            gc.freeze()


def _main(argv) -> int:
    argv = list(argv)
    commands = available_commands()
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version")):
        if "view" in commands:
            argv = ["view", *argv]
        else:
            print(
                "relightviewer: the viewer is not built yet; available now: "
                + (", ".join(commands) or "nothing")
                + ".  See `relightviewer --help`."
            )
            return 0
    parser = build_parser(argv[0] if argv[0] in commands else "")
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    prepare = getattr(args, "_prepare", None)
    background = prepare(args) if prepare is not None else contextlib.nullcontext()
    from relightviewer.imageio.atomic import output_transaction

    verb = getattr(args, "probe_verb", None)
    name = f"{args.command} {verb}" if verb else args.command
    with background, _one_line_warnings(name), _terminate_as_interrupt():
        try:
            with output_transaction():  # all outputs of the command, or none
                return int(args._run(args) or 0)
        except RelightError as exc:
            message = str(exc)
            if isinstance(exc, OptionError):  # the option as this command spells it
                message = exc.worded(flag_names(args._leaf_parser, getattr(args, "_flags", None)))
            print(f"relightviewer {name}: error: {message}", file=sys.stderr)
            return 2
        except MemoryError:
            print(f"relightviewer {name}: error: out of memory; use smaller inputs or sizes (see --help)",
                  file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"relightviewer {args.command}: interrupted", file=sys.stderr)
            return 130


class _Terminated(KeyboardInterrupt):
    """SIGTERM / SIGHUP, raised so that temporary outputs are removed on the way out."""


@contextlib.contextmanager
def _terminate_as_interrupt():
    """Turn SIGTERM and SIGHUP into an exception while a command runs (SIGINT already is one)."""

    def _raise(signum, frame):
        raise _Terminated(signum)

    old = {}
    try:
        for sig in (signal.SIGTERM, signal.SIGHUP):
            old[sig] = signal.signal(sig, _raise)
    except ValueError:  # not the main thread: leave the handlers alone
        pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def _one_line_warnings(name: str):
    """Print each warning as ``relightviewer NAME: warning: MESSAGE`` (no source line)."""

    def _show(message, category, filename, lineno, file=None, line=None):
        print(f"relightviewer {name}: warning: {message}", file=file or sys.stderr)

    saved = warnings.showwarning
    warnings.showwarning = _show
    try:
        yield
    finally:
        warnings.showwarning = saved


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
