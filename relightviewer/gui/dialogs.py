"""The viewer's modal dialogs (GL-free): which one is open, its fields, what submitting it does,
and choosing a file for it (the desktop's native dialog, recent files).

:class:`DialogControls` is the ``dialogs`` component of :class:`~relightviewer.gui.state.AppState`
(``state.dialogs``); the panel (:mod:`relightviewer.gui.panels`) draws ``state.dialog`` and calls
``state.open_dialog`` / ``submit_dialog`` / ``close_dialog`` / ``browse``, which forward here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from relightviewer.errors import InputError, RelightError
from relightviewer.gui.file_dialogs import FILTERS, NativeBrowser, RecentFiles, native_available

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["Dialog", "DialogControls"]


@dataclass
class Dialog:
    """An open modal dialog: a file to open, a tool's inputs, or the screenshot options.

    ``kind`` is ``"open_probe"``, ``"open_model"``, ``"open_texture"``, ``"screenshot"``,
    ``"save_scene"``, ``"rectify"`` (the photo for the corner picker), ``"quit"`` (the
    unsaved-changes confirmation) or ``"tool:<key>"``; ``fields`` maps field names to the (text)
    values being edited.
    """

    kind: str
    title: str
    fields: dict[str, Any]
    error: str | None = None
    #: the panel gives the first text field the keyboard focus on the first frame it draws, so
    #: text typed right after the dialog opens lands in it (then clears this)
    focus_pending: bool = True
    #: characters typed before that field took the keyboard (ImGui drops input that no widget
    #: takes in its frame); the panel hands them to the field once it is active
    typeahead: str = ""
    field_active: bool = False
    focus_field: str | None = None


class DialogControls:
    """The dialogs of one :class:`~relightviewer.gui.state.AppState`.

    Attributes
    ----------
    current : Dialog or None
        The open dialog.
    recent : RecentFiles
        Recent files per dialog kind (kept between sessions where a path was given).
    browser : NativeBrowser or None
        The desktop's file dialog in flight, if any.
    native : bool
        Whether the desktop has a file dialog (zenity/kdialog); else the path is typed.
    browser_factory : callable or None
        The portable-file-dialogs factory (tests pass a stand-in).
    """

    def __init__(self, app: AppState, recent_path=None) -> None:
        self.app = app
        self.current: Dialog | None = None
        self.recent = RecentFiles(recent_path)
        self.browser: NativeBrowser | None = None
        self.native = native_available()
        self.browser_factory = None
        self._tool_values: dict[str, dict] = {}  # each tool's last inputs

    def open(self, kind: str) -> Dialog:
        """Open the dialog for a File or Tools menu entry (its fields start from defaults)."""
        app = self.app
        if kind == "open_probe":
            self.current = Dialog(kind, "Open probe", {"path": ""})
        elif kind == "open_model":
            self.current = Dialog(kind, "Open model", {"path": ""})
        elif kind == "open_texture":
            self.current = Dialog(kind, "Open wall texture", {"path": "", "slot": "texture"})
        elif kind == "screenshot":
            self.current = Dialog(kind, "Screenshot", {"path": app.screenshots.path, "exr": app.screenshots.exr})
        elif kind == "save_scene":
            self.current = Dialog(kind, "Save scene as", {"path": str(app.default_save_folder()), "overwrite": False})
        elif kind.startswith("tool:"):
            from relightviewer.gui import tools

            tool = tools.get_tool(kind.split(":", 1)[1])
            self.current = Dialog(kind, tool.label, {**tool.defaults(), **self._tool_values.get(tool.key, {})})
        elif kind == "rectify":
            self.current = Dialog(kind, "Rectify wall photo", {"path": "", "source": "file"})
        elif kind == "quit":
            self.current = Dialog(kind, "Quit relightviewer?", {"changes": app.unsaved_changes()})
        else:
            raise InputError(f"unknown dialog {kind!r}")
        return self.current

    def submit(self) -> bool:
        """Act on the open dialog; on a user error the message stays in the dialog (and it stays
        open).  Returns True when the dialog closed."""
        app, dialog = self.app, self.current
        if dialog is None:
            return False
        f = dialog.fields
        try:
            if dialog.kind == "open_probe":
                app.open_probe(f["path"])
            elif dialog.kind == "open_model":
                app.open_model(f["path"])
            elif dialog.kind == "open_texture":
                app.open_texture(f["path"], f.get("slot", "texture"))
            elif dialog.kind == "screenshot":
                app.screenshots.request(f["path"], bool(f["exr"]))
                app.screenshots.path, app.screenshots.exr = str(f["path"]), bool(f["exr"])
            elif dialog.kind == "save_scene":
                app.save_scene_as(f["path"], bool(f.get("overwrite", False)))
            elif dialog.kind.startswith("tool:"):
                key = dialog.kind.split(":", 1)[1]
                app.run_tool(key, f)
                self._tool_values[key] = dict(f)  # the next time it opens with these inputs
            elif dialog.kind == "quit":
                app.request_quit()
            elif dialog.kind == "rectify":
                if f.get("source") == "reflectance map":
                    app.rectify_window.open_reflectance()
                else:
                    app.rectify_window.open_file(f["path"])
        except RelightError as exc:
            dialog.error = str(exc)
            return False
        if dialog.kind in FILTERS and dialog.kind != "screenshot" and str(f.get("path", "")).strip() \
                and f.get("source", "file") == "file":  # fmt: skip
            self.recent.add(dialog.kind, str(f["path"]).strip())
        self.close()
        return True

    def close(self) -> None:
        self.current = None
        if self.browser is not None:
            self.browser.kill()
            self.browser = None

    def browse(self, field: str = "path", mode: str = "open") -> NativeBrowser:
        """Open the desktop's file dialog for ``field`` of the open dialog (polled by :meth:`poll`;
        the chosen path replaces the field).  Raises :class:`InputError` without a dialog program."""
        dialog = self.current
        if dialog is None:
            raise InputError("no dialog is open")
        if not self.native:
            raise InputError("no file dialog on this desktop (install zenity or kdialog); type the path")
        if self.browser is not None:
            self.browser.kill()
        start = str(dialog.fields.get(field, "")) or self.recent.folder(dialog.kind) or ""  # the last folder
        self.browser = NativeBrowser(field, dialog.title, start, mode,
                                     FILTERS.get(dialog.kind), factory=self.browser_factory)  # fmt: skip
        return self.browser

    def poll(self) -> None:
        """Hand the native dialog's choice (if it has one now) to the open dialog's field."""
        if self.browser is None:
            return
        chosen = self.browser.poll()
        if chosen is None:
            return
        field, self.browser = self.browser.field, None
        if chosen and self.current is not None:
            self.current.fields[field] = chosen
            self.current.error = None

    def ask_quit(self) -> bool:
        """Ctrl+Q and File > Quit: quit at once when nothing would be lost, else open the
        ``quit`` dialog that lists the unsaved changes (Ctrl+Q again, or its Quit button, quits;
        Esc or Cancel keeps the app).  Returns whether the app is quitting."""
        if self.current is not None and self.current.kind == "quit":
            self.app.request_quit()
            return True
        if self.app.unsaved_changes():
            self.open("quit")
            return False
        self.app.request_quit()
        return True

    def snapshot(self) -> dict | None:
        """The open dialog as plain data (the test-script report)."""
        if self.current is None:
            return None
        fields = {k: v for k, v in self.current.fields.items() if isinstance(v, (str, bool, int, float))}
        return {"kind": self.current.kind, "error": self.current.error, "fields": fields}
