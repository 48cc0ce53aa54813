"""Is there a display to open a window on?  (No GL or ImGui imports: the check runs first.)"""

from __future__ import annotations

import os
import sys

from relightviewer.errors import InputError

__all__ = ["check_display", "has_display", "NoWindowError", "NO_DISPLAY_MESSAGE", "OFFSCREEN_NAME"]

NO_DISPLAY_MESSAGE = (
    "no display to open the viewer window on (DISPLAY is not set); "
    "plain `relightviewer` renders the viewer offscreen to a PNG, "
    "`relightviewer render -o shot.png` renders the scene offscreen, "
    "or run the viewer under a virtual display: `xvfb-run -a relightviewer view`"
)

#: File name of the offscreen picture plain ``relightviewer`` writes without a display
#: (numbered ``-2``, ``-3``, ... rather than replacing an earlier one).
OFFSCREEN_NAME = "relightviewer-view.png"


class NoWindowError(InputError):
    """A desktop window could not be opened (no X server behind ``DISPLAY``, no GL 3.3, ...);
    plain ``relightviewer`` then renders its picture offscreen instead."""


def has_display(environ=None, platform: str | None = None) -> bool:
    """Whether a ``pyglet``/``glfw`` window can open: always on Windows and macOS, on X11/Wayland
    systems only with ``DISPLAY`` or ``WAYLAND_DISPLAY`` set."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if not platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return True
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


def check_display(window: str, environ=None, platform: str | None = None) -> None:
    """Raise :class:`InputError` (the CLI prints one line, exit status 2) when a ``pyglet`` or
    ``glfw`` window cannot open because an X11/Wayland desktop has no display; ``headless``
    (EGL) needs none.  Windows and macOS always have one."""
    if window == "headless" or has_display(environ, platform):
        return
    raise InputError(NO_DISPLAY_MESSAGE)
