"""Is there a display to open a window on?  (No GL or ImGui imports: the check runs first.)"""

from __future__ import annotations

import os
import sys

from relightviewer.errors import InputError

__all__ = ["check_display", "NO_DISPLAY_MESSAGE"]

NO_DISPLAY_MESSAGE = (
    "no display to open the viewer window on (DISPLAY is not set); "
    "`relightviewer render -o shot.png` renders the scene offscreen, "
    "or run the viewer under a virtual display: `xvfb-run -a relightviewer view`"
)


def check_display(window: str, environ=None, platform: str | None = None) -> None:
    """Raise :class:`InputError` (the CLI prints one line, exit status 2) when a ``pyglet`` or
    ``glfw`` window cannot open because an X11/Wayland desktop has no display; ``headless``
    (EGL) needs none.  Windows and macOS always have one."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if window == "headless":
        return
    if not platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return
    raise InputError(NO_DISPLAY_MESSAGE)
