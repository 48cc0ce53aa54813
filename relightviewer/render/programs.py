"""Compiled GLSL programs of the renderer, one per variant, compiled on first use (moderngl).

Sources come from :func:`relightviewer.render.shaders.program_sources` (``#include`` and the
variant's ``#define`` lines); a program is cached under ``(file, sorted defines)``.
"""

from __future__ import annotations

import moderngl

from relightviewer.errors import RelightError
from relightviewer.render.shaders import (
    UniformWriter,
    declared_uniforms,
    file_uniforms,
    model_defines,
    program_sources,
    tonemap_defines,
)

__all__ = ["ProgramCache", "ShaderCompileError"]


class ShaderCompileError(RelightError):
    """A GLSL program failed to compile or link (names the file and the driver's log)."""


class ProgramCache:
    """The programs (and the attribute-less VAOs of the full-screen ones) made for one context."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._programs: dict[tuple, moderngl.Program] = {}
        self._writers: dict[int, UniformWriter] = {}
        self._fullscreen_vaos: dict[int, moderngl.VertexArray] = {}
        #: compile and hand out the ``LDR_ONLY`` variants of the programs that include
        #: ``include/output.glsl`` (the renderer sets it while it draws a frame without HDR)
        self.ldr_only = False

    def program(self, name: str, defines: dict | None = None) -> moderngl.Program:
        """``shaders/<name>`` compiled with ``defines`` (cached; ``LDR_ONLY`` added to the
        model and background programs while :attr:`ldr_only`); :class:`ShaderCompileError` on failure."""
        if self.ldr_only and name in ("model.glsl", "background.glsl"):
            defines = dict(defines or {}, LDR_ONLY=None)
        key = (name, tuple(sorted((defines or {}).items())))
        prog = self._programs.get(key)
        if prog is None:
            vs, fs, files = program_sources(name, defines)
            try:
                prog = self.ctx.program(vertex_shader=vs, fragment_shader=fs)
            except moderngl.Error as exc:
                listing = ", ".join(f"{i}={f.name}" for i, f in enumerate(files))
                raise ShaderCompileError(f"shaders/{name} {defines or ''}: {exc} (source numbers: {listing})") from exc
            self._programs[key] = prog
            # strict uniform names: one no variant of the file declares raises (a misspelling)
            self._writers[id(prog)] = UniformWriter(prog, declared_uniforms(vs, fs), f"shaders/{name} {defines or ''}",
                                                    other_variants=file_uniforms(name))  # fmt: skip
        return prog

    def uniforms(self, prog: moderngl.Program) -> UniformWriter:
        """The :class:`~relightviewer.render.shaders.UniformWriter` of a program made here."""
        return self._writers[id(prog)]

    def model(self, material_type: str, tonemap: str = "gamma", compare: bool = False, *, env_blend: bool = False,
              sun: bool = False, shadows: bool = False, single_tap: bool = False, flat: bool = False,
              diffuse_cube: bool = False, occlusion: bool = False) -> moderngl.Program:  # fmt: skip
        """The ``model.glsl`` variant: a material type, tone mapper and wall mode (``compare``);
        ``env_blend``, ``sun`` and ``shadows`` select ``ENV_BLEND``, ``SUN_LIGHT`` and
        ``SUN_SHADOWS`` (shadows imply the sun; ``single_tap``: one 2×2 PCF tap); ``flat``:
        ``SH_PER_VERTEX`` for flat-shaded parts (each triangle's vertex normals equal);
        ``diffuse_cube``: ``DIFFUSE_CUBE`` (the irradiance from a cube map, not the SH);
        ``occlusion``: ``OCCLUSION`` (per-vertex occlusion attributes)."""
        defines = model_defines(material_type, tonemap, compare=compare, env_blend=env_blend, sun=sun,
                                shadows=shadows, single_tap=single_tap, flat=flat,
                                diffuse_cube=diffuse_cube, occlusion=occlusion)  # fmt: skip
        return self.program("model.glsl", defines)

    def fullscreen(self, name: str, tonemap: str | None, extra: dict | None = None):
        """``(program, vao)`` of a full-screen program variant for a tone mapper (``None``: no
        ``TONEMAP_OP``); the VAO has no attributes (the triangle is made in the vertex shader)."""
        defines = dict(extra or {})
        if tonemap is not None:
            defines.update(tonemap_defines(tonemap))
        prog = self.program(name, defines)
        vao = self._fullscreen_vaos.get(id(prog))
        if vao is None:
            vao = self.ctx.vertex_array(prog, [])
            self._fullscreen_vaos[id(prog)] = vao
        return prog, vao

    @property
    def compiled_defines(self) -> set[tuple[str, tuple]]:
        """``(program file, sorted defines)`` of every compiled program."""
        return set(self._programs)

    @property
    def compiled_variants(self) -> set[str]:
        """Material types whose model variant has been compiled."""
        return {name.split("_", 1)[1].lower() for program, defines in self._programs if program == "model.glsl"
                for name, _ in defines if name.startswith("MATERIAL_")}  # fmt: skip

    def release(self) -> None:
        for vao in self._fullscreen_vaos.values():
            vao.release()
        self._fullscreen_vaos = {}
        for prog in self._programs.values():
            prog.release()
        self._programs = {}
        self._writers = {}
