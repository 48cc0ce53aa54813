"""GLSL sources: ``#include`` resolution and per-variant ``#define``s (no GL calls here).

Each program is one file in ``shaders/`` holding both stages::

    #version 330 core
    #include "include/common.glsl"
    #if defined VERTEX_SHADER
    ...
    #elif defined FRAGMENT_SHADER
    ...
    #endif

:func:`program_sources` returns the two stage sources: ``#include "path"`` lines are replaced by
the file (relative to ``shaders/``, each file at most once per program, nested includes
allowed), and ``#define VERTEX_SHADER`` / ``FRAGMENT_SHADER`` plus the variant's defines are
inserted right after ``#version``.  ``#line`` directives keep compiler line numbers meaningful
(source string numbers: 0 = the program file, k = the k-th included file, listed in the error).
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["program_sources", "expand_includes", "ShaderSourceError"]

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
_VERSION = re.compile(r"^\s*#\s*version\b")


class ShaderSourceError(ValueError):
    """A shader file is missing, includes itself, or lacks ``#version``."""


def expand_includes(path: Path, root: Path, seen: list[Path] | None = None) -> str:
    """Text of ``path`` with ``#include`` lines replaced (each file included once).

    ``seen`` collects the files in inclusion order (index = ``#line`` source string number).
    """
    seen = [] if seen is None else seen
    path = path.resolve()
    if path in seen:
        return ""
    if not path.is_file():
        raise ShaderSourceError(f"shader file {path} not found")
    seen.append(path)
    number = len(seen) - 1
    out = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        m = _INCLUDE.match(line)
        if m:
            target = (root / m.group(1)).resolve()
            if root.resolve() not in target.parents:
                raise ShaderSourceError(f"{path}:{lineno}: include {m.group(1)!r} leaves the shader folder")
            if not target.is_file():
                raise ShaderSourceError(f"{path}:{lineno}: included file {m.group(1)!r} not found")
            if target in seen:
                continue
            out.append(f"#line 1 {len(seen)}")
            out.append(expand_includes(target, root, seen))
            out.append(f"#line {lineno + 1} {number}")
        else:
            out.append(line)
    return "\n".join(out)


def program_sources(
    name: str, defines: dict[str, object] | None = None, root: Path | None = None
) -> tuple[str, str, list[Path]]:
    """``(vertex_source, fragment_source, files)`` of ``shaders/<name>``.

    ``defines`` maps macro names to values (``None`` or ``True`` → a bare ``#define NAME``).
    """
    if root is None:
        from relightviewer.resources import shader_dir

        root = shader_dir()
    files: list[Path] = []
    text = expand_includes(Path(root) / name, Path(root), files)
    lines = text.splitlines()
    i = next((k for k, line in enumerate(lines) if _VERSION.match(line)), None)
    if i is None:
        raise ShaderSourceError(f"{files[0]}: no #version line")
    extra = []
    for key, value in sorted((defines or {}).items()):
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ShaderSourceError(f"bad macro name {key!r}")
        extra.append(f"#define {key}" if value is None or value is True else f"#define {key} {value}")

    def stage(macro: str) -> str:
        head = lines[: i + 1] + [f"#define {macro}", *extra, f"#line {i + 2} 0"]
        return "\n".join(head + lines[i + 1 :]) + "\n"

    return stage("VERTEX_SHADER"), stage("FRAGMENT_SHADER"), files
