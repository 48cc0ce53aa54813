"""The viewer's settings remembered between sessions (GL-free): one JSON file.

``settings.json`` in ``platformdirs.user_config_dir("relightviewer")`` (``~/.config/relightviewer``
on Linux), or in ``$RELIGHTVIEWER_CONFIG_DIR`` when that is set (the tests set it to a fresh
folder).  It holds the look (exposure, gamma, tone mapper, the background and environment
controls), the window size, the folders of the last probe and model opened, the recent files
of every dialog (:class:`~relightviewer.gui.file_dialogs.RecentFiles` keeps them here, key
``recent_files``) and the screenshot folder.

* Written atomically (:func:`relightviewer.imageio.atomic.atomic_write_bytes`), when the viewer
  closes and whenever the recent files change.
* A file that cannot be read or is not a JSON object is ignored with one warning line (the
  viewer starts from its defaults) and kept beside as ``settings.json.corrupt`` on the next
  save, never silently lost; a value of the wrong type or out of range is skipped the same way.
* Keys this version does not know are kept as they were (a newer version's settings survive).
* ``relightviewer view --no-settings`` starts from the defaults and remembers nothing; so do the
  test-script and offscreen-picture modes.

A command-line ``--exposure``, ``--gamma`` or ``--size`` wins over the remembered value.  An
exposure that automatic exposure chose is not remembered: the next session meters its own first
frame, as without settings; one the user set is kept.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from relightviewer.errors import InputError, OutputError
from relightviewer.render.settings import BACKGROUND_RANGES, TONEMAPS, RenderSettings

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["ENV_VAR", "FILE_NAME", "ViewerSettings", "config_dir", "set_render_value", "LOOK_KEYS"]

#: Overrides the folder of the settings file.
ENV_VAR = "RELIGHTVIEWER_CONFIG_DIR"
FILE_NAME = "settings.json"
#: RenderSettings fields remembered (the look of the frame, not the scene's state).
LOOK_KEYS = ("exposure", "gamma", "tonemap", *BACKGROUND_RANGES)


def config_dir() -> Path:
    """``$RELIGHTVIEWER_CONFIG_DIR``, else the platform's user config folder for relightviewer."""
    override = os.environ.get(ENV_VAR)
    if override:
        return Path(override).expanduser()
    import platformdirs

    return Path(platformdirs.user_config_dir("relightviewer", appauthor=False))


def _warn(text: str) -> None:
    print(f"relightviewer view: {text}", file=sys.stderr)


def _look_value(key: str, value):
    """``value`` if it is a valid ``RenderSettings`` value for ``key``, else ValueError."""
    if key == "tonemap":
        if value not in TONEMAPS:
            raise ValueError(key)
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(key)
    RenderSettings(**{key: float(value)}).validate()
    return float(value)


def _size_value(value) -> tuple[int, int]:
    if not (isinstance(value, list) and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and 64 <= v <= 16384 for v in value)):  # fmt: skip
        raise ValueError("window_size")
    return int(value[0]), int(value[1])


def _folder_value(value) -> str:
    if not isinstance(value, str):
        raise ValueError("folder")
    return value


def _recent_value(value) -> dict:
    if not isinstance(value, dict):
        raise ValueError("recent_files")
    return value


#: Checks of the keys this version reads (others are kept untouched).
_CHECKS = {**{k: (lambda v, k=k: _look_value(k, v)) for k in LOOK_KEYS}, "window_size": _size_value,
           "probe_folder": _folder_value, "model_folder": _folder_value, "screenshot_folder": _folder_value,
           "recent_files": _recent_value}


class ViewerSettings:
    """The remembered settings: the JSON object of the file, checked key by key.

    Parameters
    ----------
    path : path or None
        The settings file; ``None`` keeps everything in memory (``--no-settings``, tests).
    """

    def __init__(self, path: Path | str | None = None) -> None:
        self.path = None if path is None else Path(path)
        #: every key of the file, unknown ones included (written back as they were)
        self.data: dict[str, Any] = {}
        self._corrupt = False
        if self.path is not None:
            self._read()

    @classmethod
    def default(cls) -> ViewerSettings:
        """The user's settings file (:func:`config_dir`); the recent files of an older version's
        ``recent.json`` in the same folder are taken over the first time."""
        stored = cls(config_dir() / FILE_NAME)
        old = config_dir() / "recent.json"
        if "recent_files" not in stored.data and old.is_file():
            from relightviewer.gui.file_dialogs import RecentFiles

            recent = RecentFiles(old)
            stored.data["recent_files"] = {k: recent.get(k) for k in recent.kinds()}
        return stored

    def _read(self) -> None:
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return
        except (OSError, UnicodeDecodeError) as exc:
            _warn(f"cannot read the settings in {self.path} ({getattr(exc, 'strerror', None) or exc}); "
                  "starting from the defaults")  # fmt: skip
            self.path = None  # not ours to replace: remember nothing this session
            return
        try:
            data = json.loads(text)
            if not isinstance(data, dict):
                raise ValueError("not a JSON object")
        except ValueError as exc:
            _warn(f"the settings in {self.path} are damaged ({str(exc)[:80]}); starting from the defaults "
                  f"(the file is kept as {self.path.name}.corrupt)")  # fmt: skip
            self._corrupt = True
            return
        bad = []
        for key, value in data.items():
            check = _CHECKS.get(key)
            try:
                if check is not None:
                    check(value)
            except ValueError:
                bad.append(key)
                continue
            self.data[key] = value
        if bad:
            _warn(f"ignoring bad values in {self.path}: {', '.join(sorted(bad))}")

    # -- values --------------------------------------------------------------------------------
    def get(self, key: str, default=None):
        return self.data.get(key, default)

    def set(self, key: str, value) -> None:
        check = _CHECKS.get(key)
        if check is not None:
            try:
                check(value)
            except ValueError:
                raise InputError(f"bad value for the setting {key!r}: {value!r}") from None
        self.data[key] = value

    def window_size(self) -> tuple[int, int] | None:
        size = self.data.get("window_size")
        return None if size is None else _size_value(size)

    def render_settings(self, exposure: float | None = None, gamma: float | None = None) -> RenderSettings:
        """The remembered look as :class:`RenderSettings`; a command-line ``exposure``/``gamma``
        (not ``None``) wins."""
        look = {k: self.data[k] for k in LOOK_KEYS if k in self.data}
        if exposure is not None:
            look["exposure"] = exposure
        if gamma is not None:
            look["gamma"] = gamma
        return RenderSettings(**look).validate()

    # -- the viewer ----------------------------------------------------------------------------
    def apply(self, state: AppState) -> None:
        """Give a new :class:`AppState` the remembered screenshot folder."""
        folder = self.data.get("screenshot_folder")
        if folder:
            state.screenshots.folder = folder

    def remember(self, state: AppState, window_size: tuple[int, int] | None = None) -> None:
        """Take this session's look, screenshot folder, last probe/model folders and window size."""
        for key in LOOK_KEYS:
            if key == "tonemap" and state.settings.tonemap == "ev":
                continue  # the false-colour diagnostic view is not a look to start in: keep the last one
            self.data[key] = getattr(state.settings, key)
        if state.auto_exposure_info:  # metered, not chosen: the next session meters its own first frame
            self.data.pop("exposure", None)
        self.data["screenshot_folder"] = str(state.screenshots.folder or "")
        for kind, key in (("open_probe", "probe_folder"), ("open_model", "model_folder")):
            folder = state.dialogs.recent.folder(kind)
            if folder:
                self.data[key] = folder
        if window_size is not None and all(64 <= int(v) <= 16384 for v in window_size):
            self.data["window_size"] = [int(window_size[0]), int(window_size[1])]

    def save(self) -> bool:
        """Write the file atomically (its folder made if needed); returns whether it was written.
        A failure is one warning line, and nothing more is written this session."""
        if self.path is None:
            return False
        from relightviewer.imageio.atomic import atomic_write_bytes

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self._corrupt and self.path.exists():
                os.replace(self.path, self.path.with_name(self.path.name + ".corrupt"))
            self._corrupt = False
            atomic_write_bytes(self.path, (json.dumps(self.data, indent=1, sort_keys=True) + "\n").encode("utf-8"))
        except (OSError, OutputError) as exc:
            _warn(f"cannot remember the settings in {self.path}: {getattr(exc, 'strerror', None) or exc}")
            self.path = None
            return False
        return True


def set_render_value(state: AppState, name: str, value) -> None:
    """Set one of the background/environment controls (:data:`BACKGROUND_RANGES`) of the view,
    clamped to its range (the panel's sliders)."""
    if name not in BACKGROUND_RANGES:
        raise InputError(f"unknown control {name!r}; controls: {', '.join(BACKGROUND_RANGES)}")
    lo, hi = BACKGROUND_RANGES[name]
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    number = min(max(number, lo), hi)
    if getattr(state.settings, name) != number:
        setattr(state.settings, name, number)
        state.changed()
