"""GLSL sources: ``#include`` resolution, per-variant ``#define``s, the variants the renderer
can ask for, and strict uniform setting (no GL calls here, no moderngl import).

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
allowed), and ``#define VERTEX_SHADER`` / ``FRAGMENT_SHADER``, the project's constants
(:data:`SHADER_CONSTANTS`: the tone-map operator ids ``TONEMAP_<NAME>`` from
:data:`relightviewer.render.tonemap.TONEMAP_IDS`) and the variant's defines are inserted right
after ``#version``.  ``#line`` directives keep compiler line numbers meaningful (source string
numbers: 0 = the program file, k = the k-th included file, listed in the error).

Variants: :func:`model_defines`, :func:`background_defines` and :func:`tonemap_defines` are the
one place that turns renderer options into defines; :func:`reachable_variants` lists every
``(program file, defines)`` the renderer can compile (a test compiles them all).

Uniforms: :func:`declared_uniforms` reads the names a stage source declares, evaluating its
``#if``/``#ifdef``/``#elif``/``#else``/``#endif`` (:func:`active_source`, a small C-style
preprocessor for conditionals and object-like macros); :class:`UniformWriter` sets uniforms
by name and raises ``KeyError`` for a name the program does not declare (a misspelling), while
a declared name the GLSL compiler optimised away is skipped.
"""

from __future__ import annotations

import difflib
import itertools
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from relightviewer.render.settings import TONEMAPS
from relightviewer.render.tonemap import TONEMAP_IDS
from relightviewer.scene.model import MATERIAL_TYPES

__all__ = [
    "program_sources",
    "expand_includes",
    "ShaderSourceError",
    "SHADER_CONSTANTS",
    "model_defines",
    "background_defines",
    "tonemap_defines",
    "reachable_variants",
    "active_source",
    "declared_uniforms",
    "program_uniforms",
    "file_uniforms",
    "UniformWriter",
]

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
_VERSION = re.compile(r"^\s*#\s*version\b")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class ShaderSourceError(ValueError):
    """A shader file is missing, includes itself, lacks ``#version``, or its preprocessor
    directives cannot be evaluated (an ``#error`` reached, an unbalanced ``#if``)."""


def _tonemap_constants() -> dict[str, int]:
    out = {}
    for name, value in TONEMAP_IDS.items():
        macro = f"TONEMAP_{name.upper()}"
        if not _IDENT.fullmatch(macro):
            raise ShaderSourceError(f"tone mapper {name!r} does not give a GLSL macro name ({macro!r})")
        out[macro] = int(value)
    return out


#: Macros every program gets (after the stage macro, before the variant's defines): the
#: tone-map operator ids ``TONEMAP_GAMMA``, ``TONEMAP_REINHARD``, ... from
#: :data:`~relightviewer.render.tonemap.TONEMAP_IDS`, compared with ``TONEMAP_OP`` in
#: ``shaders/include/tonemap.glsl``.
SHADER_CONSTANTS: dict[str, int] = _tonemap_constants()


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


_EXPANDED: dict[tuple[Path, Path], tuple[tuple[int, ...], str, tuple[Path, ...]]] = {}


def _expanded(path: Path, root: Path) -> tuple[str, tuple[Path, ...]]:
    """:func:`expand_includes` of ``path`` and its files, remembered while none of them changes.

    Every program a renderer builds expands its file again (a new context, a new variant); the
    expansion costs 2-4 ms a file, a ``stat`` per included file tells whether it is still valid.
    """
    key = (path, root)
    hit = _EXPANDED.get(key)
    if hit is not None and _mtimes(hit[2]) == hit[0]:
        return hit[1], hit[2]
    files: list[Path] = []
    text = expand_includes(path, root, files)  # a file that went away is named here
    stamp = _mtimes(files)
    if stamp is not None:
        _EXPANDED[key] = (stamp, text, tuple(files))
    return text, tuple(files)


def _mtimes(files) -> tuple[int, ...] | None:
    """Modification times of ``files`` (ns), ``None`` when one cannot be read."""
    try:
        return tuple(Path(f).stat().st_mtime_ns for f in files)
    except OSError:
        return None


def _define_line(key: str, value: object) -> str:
    if not _IDENT.fullmatch(key):
        raise ShaderSourceError(f"bad macro name {key!r}")
    return f"#define {key}" if value is None or value is True else f"#define {key} {value}"


def program_sources(
    name: str, defines: Mapping[str, object] | None = None, root: Path | None = None
) -> tuple[str, str, list[Path]]:
    """``(vertex_source, fragment_source, files)`` of ``shaders/<name>``.

    ``defines`` maps macro names to values (``None`` or ``True`` → a bare ``#define NAME``);
    a name of :data:`SHADER_CONSTANTS` cannot be redefined.
    """
    if root is None:
        from relightviewer.resources import shader_dir

        root = shader_dir()
    text, files = _expanded(Path(root) / name, Path(root))
    files = list(files)
    lines = text.splitlines()
    i = next((k for k, line in enumerate(lines) if _VERSION.match(line)), None)
    if i is None:
        raise ShaderSourceError(f"{files[0]}: no #version line")
    clash = sorted(set(defines or {}) & set(SHADER_CONSTANTS))
    if clash:
        raise ShaderSourceError(f"{', '.join(clash)} are defined by the loader (SHADER_CONSTANTS), not per variant")
    constants = [_define_line(key, value) for key, value in SHADER_CONSTANTS.items()]
    extra = [_define_line(key, value) for key, value in sorted((defines or {}).items())]

    def stage(macro: str) -> str:
        head = lines[: i + 1] + [f"#define {macro}", *constants, *extra, f"#line {i + 2} 0"]
        return "\n".join(head + lines[i + 1 :]) + "\n"

    return stage("VERTEX_SHADER"), stage("FRAGMENT_SHADER"), files


# -- variants ------------------------------------------------------------------------------------

def tonemap_defines(tonemap: str) -> dict[str, object]:
    """``{"TONEMAP_OP": id}`` of a tone mapper (:data:`~relightviewer.render.settings.TONEMAPS`)."""
    if tonemap not in TONEMAP_IDS:
        raise ValueError(f"unknown tone mapper {tonemap!r}; choose one of {', '.join(TONEMAPS)}")
    return {"TONEMAP_OP": TONEMAP_IDS[tonemap]}


def model_defines(
    material_type: str,
    tonemap: str = "gamma",
    *,
    compare: bool = False,
    env_blend: bool = False,
    sun: bool = False,
    shadows: bool = False,
    single_tap: bool = False,
    flat: bool = False,
    diffuse_cube: bool = False,
    occlusion: bool | str = False,
) -> dict[str, object]:
    """Defines of the ``model.glsl`` variant for a material type and tone mapper.

    ``compare``: ``WALL_COMPARE`` (the wall in thirds); ``env_blend``: ``ENV_BLEND`` (two probes
    mixed on the GPU); ``sun``: ``SUN_LIGHT``; ``shadows``: ``SUN_SHADOWS`` and ``SUN_LIGHT``
    (shadows imply the sun); ``single_tap``: ``SHADOW_SINGLE_TAP`` (one 2×2 PCF tap; only with
    shadows, ignored without); ``flat``: ``SH_PER_VERTEX`` (SH irradiance per vertex, for
    flat-shaded parts); ``diffuse_cube``: ``DIFFUSE_CUBE`` (E(n) from an irradiance cube map, not
    the SH); ``occlusion``: ``OCCLUSION`` (the part's precomputed occlusion of the environment,
    per-vertex attributes; ``"atlas"``: also ``OCCLUSION_ATLAS``, read from the part's share
    atlas).  Bare macros map to ``None``.
    """
    if material_type not in MATERIAL_TYPES:
        raise ValueError(f"unknown material type {material_type!r}; types: {', '.join(MATERIAL_TYPES)}")
    defines: dict[str, object] = {f"MATERIAL_{material_type.upper()}": None, **tonemap_defines(tonemap)}
    if compare:
        defines["WALL_COMPARE"] = None
    if env_blend:
        defines["ENV_BLEND"] = None
    if sun or shadows:
        defines["SUN_LIGHT"] = None
    if shadows:
        defines["SUN_SHADOWS"] = None
        if single_tap:
            defines["SHADOW_SINGLE_TAP"] = None
    if flat:
        defines["SH_PER_VERTEX"] = None
    if diffuse_cube:
        defines["DIFFUSE_CUBE"] = None
    if occlusion:
        defines["OCCLUSION"] = None
    if occlusion == "atlas":  # the shares from the part's share atlas (render.share_atlas)
        defines["OCCLUSION_ATLAS"] = None
    return defines


def background_defines(tonemap: str, *, env_blend: bool = False, sun: bool = False) -> dict[str, object]:
    """Defines of the ``background.glsl`` variant: ``TONEMAP_OP``, optional ``ENV_BLEND``
    (two probes mixed) and ``SUN_LIGHT`` (the sun-free probe plus the sun's disc)."""
    defines = tonemap_defines(tonemap)
    if env_blend:
        defines["ENV_BLEND"] = None
    if sun:
        defines["SUN_LIGHT"] = None
    return defines


#: Boolean options of :func:`model_defines`, in signature order.
_MODEL_FLAGS = ("compare", "env_blend", "sun", "shadows", "single_tap", "flat", "diffuse_cube", "occlusion")


def reachable_variants() -> list[tuple[str, dict[str, object]]]:
    """Every ``(program file, defines)`` the renderer can compile, each once.

    ``model.glsl``: every material type × tone mapper × combination of the
    :func:`model_defines` flags, option combinations giving the same defines counted once
    (``single_tap`` without ``shadows``, ``sun`` with ``shadows``); ``background.glsl``: tone
    mapper × ``env_blend`` × ``sun`` × ``BACKGROUND_BLUR``, and the ``DISPLAY_CUBE`` variant
    (``render.background.DisplayBackground``); each model and background variant also with
    ``LDR_ONLY`` (camera-only frames: ``ProgramCache.ldr_only``); ``tonemap.glsl``: tone
    mapper; ``copy.glsl``, ``shadow_depth.glsl``, ``imgui.glsl``, ``share_atlas.glsl`` and
    ``share_atlas_map.glsl`` without defines (``share_atlas.glsl`` also with ``EMPTY_MASK``);
    ``occlusion="atlas"`` (``OCCLUSION_ATLAS``) with ``flat`` only.
    """
    out: list[tuple[str, dict[str, object]]] = []
    seen: set[tuple[str, tuple]] = set()

    def add(name: str, defines: dict[str, object]) -> None:
        key = (name, tuple(sorted(defines.items())))
        if key not in seen:
            seen.add(key)
            out.append((name, defines))

    ldr = ({}, {"LDR_ONLY": None})
    for material, op, only in itertools.product(MATERIAL_TYPES, TONEMAPS, ldr):
        for flags in itertools.product((False, True), repeat=len(_MODEL_FLAGS)):
            options = dict(zip(_MODEL_FLAGS, flags, strict=True))
            add("model.glsl", model_defines(material, op, **options) | only)
            if options["occlusion"] and options["flat"]:  # a flat part's shares from its atlas (render.share_atlas)
                add("model.glsl", model_defines(material, op, **(options | {"occlusion": "atlas"})) | only)
    for op, env_blend, sun, blur, only in itertools.product(TONEMAPS, (False, True), (False, True),
                                                           ({}, {"BACKGROUND_BLUR": None}), ldr):  # fmt: skip
        add("background.glsl", background_defines(op, env_blend=env_blend, sun=sun) | blur | only)
    for only in ldr:
        add("background.glsl", {"DISPLAY_CUBE": None} | only)
    for op in TONEMAPS:
        add("tonemap.glsl", tonemap_defines(op))
    for name in ("copy.glsl", "shadow_depth.glsl", "imgui.glsl", "share_atlas.glsl", "share_atlas_map.glsl"):
        add(name, {})
    add("share_atlas.glsl", {"EMPTY_MASK": None})
    return out


# -- a small preprocessor: conditionals and object-like macros ------------------------------------

_DIRECTIVE = re.compile(r"^\s*#\s*(\w*)\s*(.*?)\s*$")
_TOKEN = re.compile(r"\s*(?:(0[xX][0-9A-Fa-f]+|\d+)[uU]?|([A-Za-z_]\w*)|(&&|\|\||<<|>>|<=|>=|==|!=|[-+*/%<>&^|!~()]))")
_BINARY = {
    "||": (1, lambda a, b: int(bool(a) or bool(b))), "&&": (2, lambda a, b: int(bool(a) and bool(b))),
    "|": (3, lambda a, b: a | b), "^": (4, lambda a, b: a ^ b), "&": (5, lambda a, b: a & b),
    "==": (6, lambda a, b: int(a == b)), "!=": (6, lambda a, b: int(a != b)),
    "<": (7, lambda a, b: int(a < b)), ">": (7, lambda a, b: int(a > b)),
    "<=": (7, lambda a, b: int(a <= b)), ">=": (7, lambda a, b: int(a >= b)),
    "<<": (8, lambda a, b: a << b), ">>": (8, lambda a, b: a >> b),
    "+": (9, lambda a, b: a + b), "-": (9, lambda a, b: a - b),
    "*": (10, lambda a, b: a * b), "/": (10, lambda a, b: int(a / b)), "%": (10, lambda a, b: a % b),
}  # fmt: skip


def _strip_comments(text: str) -> str:
    """``text`` without ``//`` and ``/* */`` comments (a block comment keeps its newlines)."""
    text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n") or " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def _tokens(expr: str, where: str) -> list[str]:
    out, pos = [], 0
    expr = expr.rstrip()
    while pos < len(expr):
        m = _TOKEN.match(expr, pos)
        if m is None:
            raise ShaderSourceError(f"{where}: cannot read {expr[pos:]!r} in a #if expression")
        out.append(m.group(m.lastindex))
        pos = m.end()
    return out


def _evaluate(expr: str, macros: dict[str, str | None], where: str) -> int:
    """Value of a ``#if``/``#elif`` expression (GLSL rules: an undefined name is an error)."""
    raw = _tokens(expr, where)
    toks: list[str] = []
    i = 0
    while i < len(raw):  # `defined NAME` and `defined ( NAME )` before macro expansion
        if raw[i] == "defined":
            paren = i + 1 < len(raw) and raw[i + 1] == "("
            j = i + 2 if paren else i + 1
            if j >= len(raw) or not _IDENT.fullmatch(raw[j]) or (paren and (j + 1 >= len(raw) or raw[j + 1] != ")")):
                raise ShaderSourceError(f"{where}: bad 'defined' in {expr!r}")
            toks.append("1" if raw[j] in macros else "0")
            i = j + 2 if paren else j + 1
        else:
            toks.append(raw[i])
            i += 1

    def expand(tokens: list[str], active: frozenset[str]) -> list[str]:
        out: list[str] = []
        for t in tokens:
            if _IDENT.fullmatch(t) and t in macros and t not in active:
                body = macros[t]
                if body is None:
                    raise ShaderSourceError(f"{where}: macro {t} has no value usable in {expr!r}")
                out.extend(expand(_tokens(body, where), active | {t}))
            elif _IDENT.fullmatch(t):
                raise ShaderSourceError(f"{where}: undefined name {t!r} in #if expression {expr!r}")
            else:
                out.append(t)
        return out

    toks = expand(toks, frozenset())
    pos = 0

    def unary() -> int:
        nonlocal pos
        if pos >= len(toks):
            raise ShaderSourceError(f"{where}: incomplete #if expression {expr!r}")
        t = toks[pos]
        pos += 1
        if t == "(":
            value = binary(1)
            if pos >= len(toks) or toks[pos] != ")":
                raise ShaderSourceError(f"{where}: missing ')' in {expr!r}")
            pos += 1
            return value
        if t in ("!", "~", "-", "+"):
            v = unary()
            return {"!": int(not v), "~": ~v, "-": -v, "+": v}[t]
        if t[0].isdigit():
            return int(t, 0) if not (len(t) > 1 and t[0] == "0" and t[1].isdigit()) else int(t, 8)
        raise ShaderSourceError(f"{where}: unexpected {t!r} in {expr!r}")

    def binary(min_prec: int) -> int:
        nonlocal pos
        left = unary()
        while pos < len(toks) and toks[pos] in _BINARY and _BINARY[toks[pos]][0] >= min_prec:
            prec, fn = _BINARY[toks[pos]]
            pos += 1
            right = binary(prec + 1)
            try:
                left = fn(left, right)
            except ZeroDivisionError:
                raise ShaderSourceError(f"{where}: division by zero in {expr!r}") from None
        return left

    value = binary(1)
    if pos != len(toks):
        raise ShaderSourceError(f"{where}: unexpected {toks[pos]!r} in {expr!r}")
    return value


def active_source(source: str, where: str = "shader") -> str:
    """The lines of a stage source its preprocessor keeps, comments and directives removed.

    Evaluates ``#if``, ``#ifdef``, ``#ifndef``, ``#elif``, ``#else``, ``#endif`` with the
    object-like macros ``#define``d (and ``#undef``ed) above them in active lines; an active
    ``#error`` raises :class:`ShaderSourceError` as the compiler would fail.  Other directives
    (``#version``, ``#line``, ``#extension``, ``#pragma``) are dropped.  Macros are not
    expanded in the kept lines (the project's sources use macros only in directives).
    """
    text = _strip_comments(source.replace("\\\n", ""))
    # object-like macro -> its body; None: no value usable in a #if (bare or function-like)
    macros: dict[str, str | None] = {}
    # one entry per open #if: (enclosing region active, this branch active, a branch was taken)
    stack: list[tuple[bool, bool, bool]] = []
    active = True
    out: list[str] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        m = _DIRECTIVE.match(line)
        if m is None:
            if active:
                out.append(line)
            continue
        d, rest = m.group(1), m.group(2)
        at = f"{where}:{lineno}"
        if d in ("if", "ifdef", "ifndef"):
            if not active:
                taken = False
            elif d == "if":
                taken = bool(_evaluate(rest, macros, at))
            else:
                name = rest.split()[0] if rest.split() else ""
                if not _IDENT.fullmatch(name):
                    raise ShaderSourceError(f"{at}: #{d} needs a macro name")
                taken = (name in macros) == (d == "ifdef")
            stack.append((active, taken, taken))
            active = taken
        elif d in ("elif", "else", "endif"):
            if not stack:
                raise ShaderSourceError(f"{at}: #{d} without #if")
            outer, _, done = stack.pop()
            if d == "endif":
                active = outer
                continue
            taken = outer and not done and (d == "else" or bool(_evaluate(rest, macros, at)))
            stack.append((outer, taken, done or taken))
            active = taken
        elif not active:
            continue
        elif d == "define":
            dm = re.match(r"([A-Za-z_]\w*)(\(?)(.*)$", rest)
            if dm is None:
                raise ShaderSourceError(f"{at}: bad #define {rest!r}")
            body = dm.group(3).strip()
            macros[dm.group(1)] = None if dm.group(2) or not body else body
        elif d == "undef":
            macros.pop(rest.strip(), None)
        elif d == "error":
            raise ShaderSourceError(f"{at}: #error {rest}")
    if stack:
        raise ShaderSourceError(f"{where}: {len(stack)} #if without #endif")
    return "\n".join(out)


_UNIFORM = re.compile(r"\buniform\b([^;{]*)([;{])")


def _split_top_level(text: str) -> list[str]:
    parts, depth, start = [], 0, 0
    for k, c in enumerate(text):
        if c in "([":
            depth += 1
        elif c in ")]":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(text[start:k])
            start = k + 1
    parts.append(text[start:])
    return parts


def declared_uniforms(*sources: str) -> frozenset[str]:
    """Names of the uniforms the stage sources declare in their active lines (array
    declarations give their plain name, as ``moderngl.Program.get`` takes it).

    Each source is a complete stage (as :func:`program_sources` returns it); its conditionals
    are evaluated by :func:`active_source`.  Uniform blocks are not supported (none is used).
    """
    names: set[str] = set()
    for k, source in enumerate(sources):
        for m in _UNIFORM.finditer(active_source(source, f"source {k}")):
            if m.group(2) == "{":
                raise ShaderSourceError(f"source {k}: uniform blocks are not supported (uniform{m.group(1)}{{)")
            for piece in _split_top_level(m.group(1)):
                declarator = re.sub(r"\[[^\]]*\]", "", piece.split("=", 1)[0])
                words = _IDENT.findall(declarator)
                if not words:
                    raise ShaderSourceError(f"source {k}: cannot read the uniform declaration {m.group(0)!r}")
                names.add(words[-1])
    return frozenset(names)


def program_uniforms(name: str, defines: Mapping[str, object] | None = None) -> frozenset[str]:
    """:func:`declared_uniforms` of both stages of ``shaders/<name>`` with ``defines``."""
    vs, fs, _ = program_sources(name, defines)
    return declared_uniforms(vs, fs)


def file_uniforms(name: str, root: Path | None = None) -> frozenset[str]:
    """Every uniform name declared anywhere in ``shaders/<name>`` and its includes, whatever
    the defines (conditionals ignored): a superset of the union over its reachable variants
    (e.g. ``background.glsl`` lists the shadow uniforms of ``include/sun.glsl``), for
    :class:`UniformWriter`'s ``other_variants``; still no misspelt name is in it."""
    if root is None:
        from relightviewer.resources import shader_dir

        root = shader_dir()
    text = _strip_comments(_expanded(Path(root) / name, Path(root))[0])
    kept = "\n".join(line for line in text.splitlines() if _DIRECTIVE.match(line) is None)
    return declared_uniforms(kept)


# -- strict uniform setting ----------------------------------------------------------------------

class UniformWriter:
    """Set a compiled program's uniforms by name; a name the program does not declare raises.

    Parameters
    ----------
    program : moderngl.Program
        The compiled and linked program (anything with ``get(name, default)``).
    declared : iterable of str
        The uniform names its final sources declare (:func:`declared_uniforms` of the two
        stage sources it was compiled from, or :func:`program_uniforms`).
    label : str
        Names the program in errors, e.g. ``"shaders/model.glsl {'MATERIAL_GLASS': None}"``.
    other_variants : iterable of str, optional
        Names declared by other variants of the same file (e.g. :func:`file_uniforms`): skipped
        silently like optimised-out ones, so a caller may set a material's uniforms on every
        variant; a name in neither set still raises.  Empty by default (strict per variant).

    Notes
    -----
    :meth:`set` and :meth:`write` raise ``KeyError`` naming the program and the name when
    ``name`` is declared by no stage (a misspelling, or a uniform this variant does not have);
    a declared name the GLSL compiler removed as unused (``program.get`` gives ``None``) is
    skipped and the call returns ``False``.
    """

    def __init__(self, program: Any, declared: Iterable[str], label: str, *, other_variants: Iterable[str] = ()):
        self.program = program
        self.declared = frozenset(declared)
        self.label = label
        self.other_variants = frozenset(other_variants) - self.declared

    def __contains__(self, name: str) -> bool:
        return name in self.declared

    def member(self, name: str):
        """The program's uniform ``name`` or ``None`` (optimised out, or only declared by
        another variant); ``KeyError`` if no stage declares it."""
        if name in self.declared:
            return self.program.get(name, None)
        if name in self.other_variants:
            return None
        close = difflib.get_close_matches(name, sorted(self.declared), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise KeyError(f"{self.label}: no stage declares a uniform {name!r}{hint}")

    def set(self, name: str, value) -> bool:
        """``uniform.value = value``; ``False`` where the compiler removed the uniform."""
        member = self.member(name)
        if member is None:
            return False
        member.value = value
        return True

    def write(self, name: str, data: bytes) -> bool:
        """``uniform.write(data)`` (raw bytes, e.g. a column-major matrix); ``False`` where
        the compiler removed the uniform."""
        member = self.member(name)
        if member is None:
            return False
        member.write(data)
        return True
