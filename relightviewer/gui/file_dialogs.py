"""File choosing for the viewer's dialogs: the desktop's own file dialog when there is one, the typed
path otherwise, and a short list of recent files (GL-free).

The native dialogs are imgui-bundle's ``portable_file_dialogs`` (pfd): on Linux it runs ``zenity``,
``kdialog``, ``matedialog`` or ``qarma`` in a child process (Windows and macOS have their own), so a
:class:`NativeBrowser` is polled once a frame and never blocks the window.  Without any of those
programs the *Browse...* button is disabled with the reason and the path is typed as before.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

__all__ = ["NATIVE_PROGRAMS", "FILTERS", "native_available", "NativeBrowser", "RecentFiles"]

#: What pfd runs on Linux/BSD, in its own order of preference.
NATIVE_PROGRAMS = ("zenity", "matedialog", "qarma", "kdialog")

#: File-type filters of the native dialog per dialog kind (pfd's ``[label, patterns, ...]`` pairs).
FILTERS = {
    "open_probe": ["Light probes (.hdr .exr)", "*.hdr *.pic *.rgbe *.exr", "All files", "*"],
    "open_model": ["Models (OBJ glTF PLY, scene.json)", "*.obj *.gltf *.glb *.ply *.json", "All files", "*"],
    "open_texture": ["Images (PNG JPEG TIFF HDR EXR)", "*.png *.jpg *.jpeg *.tif *.tiff *.hdr *.exr",
                     "All files", "*"],  # fmt: skip
    "rectify": ["Photos and maps", "*.png *.jpg *.jpeg *.tif *.tiff *.hdr *.exr", "All files", "*"],
    "screenshot": ["PNG", "*.png"],
}


def native_available(platform: str | None = None, which: Callable[[str], str | None] = shutil.which) -> bool:
    """Whether a native file dialog can open: always on Windows and macOS; elsewhere when one of
    :data:`NATIVE_PROGRAMS` is installed and there is a display to show it on."""
    platform = sys.platform if platform is None else platform
    if platform.startswith(("win", "darwin")):
        return True
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False
    return any(which(p) for p in NATIVE_PROGRAMS)


def _pfd_factory(mode: str):
    from imgui_bundle import portable_file_dialogs as pfd

    return {"open": pfd.open_file, "save": pfd.save_file, "folder": pfd.select_folder}[mode]


class NativeBrowser:
    """One native file dialog in flight for one field of the open dialog.

    ``mode`` is ``open`` (an existing file), ``save`` (a file to write) or ``folder``.  ``factory``
    (tests) makes the pfd object from ``(title, default_path[, filters])``; it must have
    ``ready(timeout)``, ``result()`` and ``kill()``.
    """

    def __init__(self, field: str, title: str, default: str = "", mode: str = "open", filters=None, factory=None):
        self.field = field
        self.mode = mode
        make = factory or _pfd_factory(mode)
        start = str(Path(default).expanduser()) if default else str(Path.cwd())
        if mode == "folder":
            self._dialog = make(title, start)
        else:
            self._dialog = make(title, start, list(filters) if filters else ["All files", "*"])

    def poll(self) -> str | None:
        """``None`` while the dialog is open; then the chosen path, or ``""`` when cancelled."""
        if not self._dialog.ready(0):
            return None
        result = self._dialog.result()
        if isinstance(result, (list, tuple)):
            result = result[0] if result else ""
        return str(result or "")

    def kill(self) -> None:
        self._dialog.kill()


class RecentFiles:
    """The last files opened per dialog kind (most recent first, at most ``limit`` each), kept
    between sessions in the viewer's settings (``path`` a
    :class:`~relightviewer.gui.settings.ViewerSettings`: its key ``recent_files``) or in a JSON
    file of their own (``path`` a path); a file that is unreadable or not ours is ignored (and
    replaced on the next save), never an error."""

    def __init__(self, path=None, limit: int = 8):
        from relightviewer.gui.settings import ViewerSettings

        self.store = path if isinstance(path, ViewerSettings) else None
        self.path = None if path is None or self.store is not None else Path(path)
        self.limit = int(limit)
        self._items: dict[str, list[str]] = {}
        if self.path is not None or self.store is not None:
            try:
                data = self.store.get("recent_files", {}) if self.store is not None else \
                    json.loads(self.path.read_text(encoding="utf-8"))  # fmt: skip
            except (OSError, ValueError):
                data = {}
            if isinstance(data, dict):
                self._items = {str(k): [str(p) for p in v if isinstance(p, str)][: self.limit]
                               for k, v in data.items() if isinstance(v, list)}  # fmt: skip

    def get(self, kind: str) -> list[str]:
        """The recent files of ``kind`` that still exist."""
        return [p for p in self._items.get(kind, []) if Path(p).exists()]

    def kinds(self) -> list[str]:
        """The dialog kinds with recent files."""
        return list(self._items)

    def folder(self, kind: str) -> str | None:
        """The folder of the last file of ``kind`` opened, if it still exists (the native file
        dialog starts there)."""
        for p in self._items.get(kind, []):
            if Path(p).parent.is_dir():
                return str(Path(p).parent)
        return None

    def add(self, kind: str, path) -> None:
        text = str(Path(path).expanduser().resolve())
        items = [p for p in self._items.get(kind, []) if p != text]
        self._items[kind] = [text, *items][: self.limit]
        self._save()

    def _save(self) -> None:
        if self.store is not None:
            self.store.set("recent_files", dict(self._items))
            self.store.save()
            return
        if self.path is None:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(self.path.name + ".tmp")
            tmp.write_text(json.dumps(self._items, indent=1), encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError as exc:  # a read-only home: the list lives for this session only
            print(f"relightviewer view: cannot remember recent files in {self.path}: {exc.strerror}",
                  file=sys.stderr)  # fmt: skip
            self.path = None
