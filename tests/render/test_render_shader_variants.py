"""Shader variants and uniforms: every variant the renderer can ask for compiles and links, the
tone-map ids come from one table, the defines come from one set of rules, and a uniform set
from Python must be declared by the program (relightviewer.render.shaders)."""

from __future__ import annotations

import re
import time
from collections import Counter
from pathlib import Path

import pytest

from relightviewer.render.settings import TONEMAPS
from relightviewer.render.shaders import (
    SHADER_CONSTANTS,
    ShaderSourceError,
    UniformWriter,
    active_source,
    background_defines,
    declared_uniforms,
    file_uniforms,
    model_defines,
    program_sources,
    program_uniforms,
    reachable_variants,
    tonemap_defines,
)
from relightviewer.render.tonemap import TONEMAP_IDS
from relightviewer.resources import shader_dir
from relightviewer.scene.model import MATERIAL_TYPES

SHADERS = shader_dir()
ROOT = Path(__file__).resolve().parents[2]


def _glsl_files() -> list[Path]:
    return sorted(SHADERS.rglob("*.glsl"))


# -- one table for the tone-map ids ---------------------------------------------------------------

def test_tonemap_ids_are_generated_from_the_table():
    assert SHADER_CONSTANTS == {f"TONEMAP_{name.upper()}": i for i, name in enumerate(TONEMAPS)}
    assert TONEMAP_IDS == {name: i for i, name in enumerate(TONEMAPS)}
    vs, fs, _ = program_sources("tonemap.glsl", tonemap_defines("aces"))
    for source in (vs, fs):
        lines = source.splitlines()
        for macro, value in SHADER_CONSTANTS.items():
            assert f"#define {macro} {value}" in lines
        assert "#define TONEMAP_OP 2" in lines
    # no GLSL file keeps its own copy of the numbers ...
    for path in _glsl_files():
        assert not re.search(r"#\s*define\s+TONEMAP_(?!OP\b)\w+", path.read_text()), path
    # ... and every operator of the table has its branch in the shader
    text = (SHADERS / "include" / "tonemap.glsl").read_text()
    for name in TONEMAP_IDS:
        assert f"TONEMAP_OP == TONEMAP_{name.upper()}" in text


def test_constants_cannot_be_redefined_per_variant():
    with pytest.raises(ShaderSourceError, match="TONEMAP_AGX"):
        program_sources("tonemap.glsl", {"TONEMAP_OP": 0, "TONEMAP_AGX": 7})


def test_an_operator_without_a_glsl_branch_is_an_error():
    """A TONEMAP_OP no branch handles reaches the shader's #error (not a silent gamma curve)."""
    vs, fs, _ = program_sources("tonemap.glsl", {"TONEMAP_OP": len(TONEMAPS)})
    active_source(vs)  # the vertex stage does not include the tone mapping
    with pytest.raises(ShaderSourceError, match="#error.*TONEMAP_OP"):
        active_source(fs)
    vs, fs, _ = program_sources("tonemap.glsl")
    with pytest.raises(ShaderSourceError, match="TONEMAP_OP is not defined"):
        active_source(fs)


# -- one set of rules for the defines --------------------------------------------------------------

def test_model_defines_rules():
    assert model_defines("glass") == {"MATERIAL_GLASS": None, "TONEMAP_OP": 0}
    assert model_defines("mirror", "agx", compare=True, env_blend=True, flat=True) == {
        "MATERIAL_MIRROR": None, "TONEMAP_OP": 3, "WALL_COMPARE": None, "ENV_BLEND": None, "SH_PER_VERTEX": None,
    }  # fmt: skip
    sun = {"MATERIAL_DIFFUSE": None, "TONEMAP_OP": 0, "SUN_LIGHT": None}
    assert model_defines("diffuse", sun=True) == sun
    assert model_defines("diffuse", shadows=True) == {**sun, "SUN_SHADOWS": None}  # shadows imply the sun
    assert model_defines("diffuse", sun=True, shadows=True) == model_defines("diffuse", shadows=True)
    assert model_defines("diffuse", sun=True, single_tap=True) == sun  # single tap only with shadows
    assert model_defines("diffuse", shadows=True, single_tap=True) == {
        **sun, "SUN_SHADOWS": None, "SHADOW_SINGLE_TAP": None,
    }  # fmt: skip
    with pytest.raises(ValueError, match="unknown material type 'metal'"):
        model_defines("metal")
    with pytest.raises(ValueError, match="unknown tone mapper 'filmic'"):
        model_defines("glass", "filmic")
    assert background_defines("reinhard") == {"TONEMAP_OP": 1}
    assert background_defines("gamma", env_blend=True, sun=True) == {
        "TONEMAP_OP": 0, "ENV_BLEND": None, "SUN_LIGHT": None,
    }  # fmt: skip
    with pytest.raises(ValueError, match="unknown tone mapper"):
        tonemap_defines("none")


def test_reachable_variants_are_every_combination_once():
    variants = reachable_variants()
    keys = [(name, tuple(sorted(d.items()))) for name, d in variants]
    assert len(keys) == len(set(keys))
    counts = Counter(name for name, _ in variants)
    # model: material x tone mapper x compare x blend x {no sun, sun, shadows, single-tap shadows} x flat
    # x diffuse cube x occlusion x LDR_ONLY; background: tone mapper x blend x sun x blur x LDR_ONLY, and
    # the display cube with and without LDR_ONLY; the share atlas (OCCLUSION_ATLAS) where flat and occlusion
    n_ops, n_mat = len(TONEMAPS), len(MATERIAL_TYPES)
    atlas = n_mat * n_ops * 2 * 2 * 4 * 2 * 2
    assert counts == {"model.glsl": n_mat * n_ops * 2 * 2 * 4 * 2 * 2 * 2 * 2 + atlas,
                      "background.glsl": n_ops * 16 + 2, "tonemap.glsl": n_ops, "copy.glsl": 1,
                      "shadow_depth.glsl": 1, "imgui.glsl": 1, "share_atlas.glsl": 2,
                      "share_atlas_map.glsl": 1}  # fmt: skip
    assert ("model.glsl", model_defines("glossy", "aces", compare=True, shadows=True, single_tap=True)) in variants
    assert {name for name, _ in variants} == {p.name for p in SHADERS.glob("*.glsl")}  # every program file


# -- a small preprocessor -----------------------------------------------------------------------

def _kept(source: str) -> list[str]:
    return [line.strip() for line in active_source(source).splitlines() if line.strip()]


def test_active_source_conditionals():
    src = """#version 330 core
#define A
#define N 2
#define M N
#if defined A && !defined B
a_and_not_b;
#  ifdef C
c;
#  elif N == 2 || defined(C)
n_is_2;
#  else
never;
#  endif
#elif 1
never_elif;
#else
never_else;
#endif
#ifndef B
#define B 5
#endif
#if B == 5 && M * 2 == 4 && (N << 1) == 4
b_is_5;
#endif
#undef A
#ifdef A
never_undef;
#endif
#if 0
#error "inactive #error is ignored"
#define A
#endif
#ifdef A
never_define_inactive;
#endif
"""
    assert _kept(src) == ["a_and_not_b;", "n_is_2;", "b_is_5;"]


def test_active_source_errors_and_comments():
    assert _kept("// #if 0 in a comment\nx; /* #endif\n*/ y;\n#if 1 // comment\nz;\n#endif\n") == ["x;", "y;", "z;"]
    with pytest.raises(ShaderSourceError, match="#error stop"):
        active_source("#if 1\n#error stop\n#endif\n")
    with pytest.raises(ShaderSourceError, match="without #endif"):
        active_source("#if 1\nx;\n")
    with pytest.raises(ShaderSourceError, match="#endif without #if"):
        active_source("#endif\n")
    with pytest.raises(ShaderSourceError, match="undefined name 'FOO'"):
        active_source("#if FOO == 1\n#endif\n")
    with pytest.raises(ShaderSourceError, match="no value"):
        active_source("#define F(x) x\n#if F\n#endif\n")


def test_declared_uniforms_parse():
    src = """#version 330 core
uniform highp vec3 u_a[3];      // array: the plain name
uniform float u_b, u_c[2];
layout(std140) uniform mat4 u_d;
// uniform float u_commented;
#if defined X
uniform float u_only_with_x;
#endif
float uniformity;
"""
    assert declared_uniforms(src) == {"u_a", "u_b", "u_c", "u_d"}
    assert declared_uniforms(src.replace("#version 330 core", "#version 330 core\n#define X")) >= {"u_only_with_x"}


def test_declared_uniforms_follow_the_variant():
    diffuse = program_uniforms("model.glsl", model_defines("diffuse"))
    assert {"u_albedo", "u_sh_irradiance", "u_env_rot", "u_exposure_scale", "u_inv_gamma", "u_tex0"} <= diffuse
    assert not diffuse & {"u_f0", "u_ior", "u_tint", "u_roughness", "u_env", "u_tex1", "u_sun_dir"}
    assert {"u_f0", "u_env"} <= program_uniforms("model.glsl", model_defines("mirror"))
    assert {"u_ior", "u_tint", "u_env"} <= program_uniforms("model.glsl", model_defines("glass"))
    glossy = program_uniforms("model.glsl", model_defines("glossy", env_blend=True, compare=True))
    assert {"u_roughness", "u_glossy_lo", "u_env_b", "u_env_mix", "u_tex1", "u_tex2"} <= glossy
    single = program_uniforms("model.glsl", model_defines("diffuse", shadows=True, single_tap=True))
    assert {"u_shadow_map", "u_shadow_radius", "u_sun_dir"} <= single  # declared (the compiler drops radius)
    background = program_uniforms("background.glsl", background_defines("gamma", sun=True))
    assert "u_sun_l" in background and "u_shadow_map" not in background
    assert program_uniforms("imgui.glsl") == {"ProjMtx", "Texture"}
    assert file_uniforms("model.glsl") >= diffuse | glossy | single


# -- strict uniforms (no GL: a stand-in program) ----------------------------------------------------

class _Member:
    def __init__(self):
        self.value, self.data = None, None

    def write(self, data):
        self.data = data


def test_uniform_writer_rules():
    members = {"u_used": _Member()}
    program = type("P", (), {"get": lambda self, name, default=None: members.get(name, default)})()
    w = UniformWriter(program, {"u_used", "u_optimised_out"}, "shaders/test.glsl {}")
    assert w.set("u_used", 1.5) is True and members["u_used"].value == 1.5
    assert w.write("u_used", b"abcd") is True and members["u_used"].data == b"abcd"
    assert w.set("u_optimised_out", 2.0) is False  # declared, removed by the compiler: skipped
    assert "u_used" in w and "u_usde" not in w
    with pytest.raises(KeyError, match=r"shaders/test.glsl.*'u_usde'.*did you mean u_used"):
        w.set("u_usde", 1.0)
    with pytest.raises(KeyError, match="u_other"):
        w.write("u_other", b"")
    relaxed = UniformWriter(program, {"u_used"}, "shaders/test.glsl", other_variants={"u_other"})
    assert relaxed.set("u_other", 1.0) is False
    with pytest.raises(KeyError, match="u_usde"):
        relaxed.set("u_usde", 1.0)


# -- the GLSL itself ------------------------------------------------------------------------------

def test_full_screen_triangle_is_in_one_include():
    for path in _glsl_files():
        text = path.read_text()
        assert ("gl_VertexID" in text) == (path.name == "fullscreen.glsl"), path
    for name in ("background.glsl", "tonemap.glsl", "copy.glsl"):
        assert '#include "include/fullscreen.glsl"' in (SHADERS / name).read_text()


def test_sh_basis_constants_only_in_sh_basis_glsl():
    constants = ("0.282094791773878", "0.488602511902920", "1.092548430592079", "0.315391565252520",
                 "0.546274215296040", "0.2820947", "0.4886025", "1.0925484", "0.3153915", "0.5462742")
    holders = {p.name for p in _glsl_files() if any(c in p.read_text() for c in constants)}
    assert holders == {"sh_basis.glsl"}


def test_imgui_shader_is_a_shader_file():
    text = (ROOT / "relightviewer" / "gui" / "imgui_renderer.py").read_text()
    assert "#version" not in text and 'program_sources("imgui.glsl")' in text


_FUNCTION = re.compile(r"^\s*(?:void|bool|int|float|[biu]?vec[234]|mat[234])\s+(\w+)\s*\([^;]*$", re.M)


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_every_glsl_function_is_called_in_some_variant():
    """No dead GLSL: each function defined in shaders/ is called by some reachable variant
    (a function used only under one #ifdef counts: it is checked in that variant's source)."""
    defined = {name for path in _glsl_files() for name in _FUNCTION.findall(path.read_text())} - {"main"}
    assert {"tonemap_display", "sun_visibility_at", "fullscreen_ndc", "glossy_lookup"} <= defined
    called: set[str] = set()
    # the other programs first: the loop ends as soon as every function was seen called
    for name, defines in sorted(_compiled_variants(), key=lambda v: v[0] == "model.glsl"):
        for source in program_sources(name, defines)[:2]:
            text = active_source(source)
            called |= {f for f in defined - called if len(re.findall(rf"\b{f}\s*\(", text)) >= 2}
        if not defined - called:
            break
    assert defined - called == set()


# -- GL: compile and link every reachable variant -----------------------------------------------------

def _compiled_variants():
    """The reachable variants with the tone mapper factored out: every model variant with the
    first tone mapper, and every tone mapper for each material with all model flags off and on.
    The tone mapper only selects a branch of include/tonemap.glsl called from emit() in
    include/output.glsl, independent of the model flags (so 528 of 2,048 model programs, each
    flag combination compiled at least once)."""
    first = TONEMAPS[0]
    out = []
    for name, defines in reachable_variants():
        if name != "model.glsl" or (defines.get("TONEMAP_OP") == TONEMAP_IDS[first] and "LDR_ONLY" not in defines):
            out.append((name, defines))
    flags = ("compare", "env_blend", "shadows", "flat", "diffuse_cube", "occlusion")
    for material in MATERIAL_TYPES:
        for op in TONEMAPS[1:]:
            for on in (False, True):
                out.append(("model.glsl", model_defines(material, op, **dict.fromkeys(flags, on))))
        # LDR_ONLY changes only emit() (include/output.glsl), like the tone mapper: all flags off and on
        for on in (False, True):
            out.append(("model.glsl", model_defines(material, first, **dict.fromkeys(flags, on)) | {"LDR_ONLY": None}))
    return out


def test_compiled_variants_cover_every_flag_combination():
    strip = {"TONEMAP_OP", "LDR_ONLY"}
    every = {(n, tuple(sorted((k, v) for k, v in d.items() if k not in strip))) for n, d in reachable_variants()}
    compiled = {(n, tuple(sorted((k, v) for k, v in d.items() if k not in strip))) for n, d in _compiled_variants()}
    assert compiled == every
    ops = {d.get("TONEMAP_OP") for n, d in _compiled_variants() if n == "model.glsl"}
    assert ops == {TONEMAP_IDS[op] for op in TONEMAPS}
    ldr_only = {m for n, d in _compiled_variants() if n == "model.glsl" and "LDR_ONLY" in d
                for m in MATERIAL_TYPES if f"MATERIAL_{m.upper()}" in d}
    assert ldr_only == set(MATERIAL_TYPES)


@pytest.mark.gl
@pytest.mark.slow  # 642 programs: 3 s at load 3, 10+ s loaded
def test_every_reachable_variant_compiles_and_links(gl_ctx):
    """All flag combinations of every program (:func:`_compiled_variants`) compile and link on
    this driver; the uniforms the driver reports active are a subset of those declared_uniforms
    reads from the sources."""
    import moderngl

    variants = _compiled_variants()
    t0 = time.perf_counter()
    failures = []
    for name, defines in variants:
        vs, fs, _ = program_sources(name, defines)
        try:
            prog = gl_ctx.program(vertex_shader=vs, fragment_shader=fs)
        except moderngl.Error as exc:
            failures.append(f"{name} {defines}: {' | '.join(str(exc).split()[:60])}")
            continue
        try:
            active = {k for k in prog if isinstance(prog[k], moderngl.Uniform)}
            missing = active - declared_uniforms(vs, fs)
            if missing:
                failures.append(f"{name} {defines}: active but not declared: {sorted(missing)}")
        finally:
            prog.release()
    elapsed = time.perf_counter() - t0
    assert not failures, f"{len(failures)} of {len(variants)} variants fail:\n" + "\n".join(failures[:5])
    print(f"{len(variants)} variants compiled and linked in {elapsed:.1f} s")


@pytest.mark.gl
def test_unknown_tonemap_op_fails_to_compile(gl_ctx):
    import moderngl

    vs, fs, _ = program_sources("tonemap.glsl", {"TONEMAP_OP": len(TONEMAPS)})
    with pytest.raises(moderngl.Error):
        gl_ctx.program(vertex_shader=vs, fragment_shader=fs)


@pytest.mark.gl
def test_uniform_writer_on_a_compiled_program(gl_ctx):
    defines = model_defines("diffuse", shadows=True, single_tap=True)
    vs, fs, _ = program_sources("model.glsl", defines)
    prog = gl_ctx.program(vertex_shader=vs, fragment_shader=fs)
    try:
        w = UniformWriter(prog, declared_uniforms(vs, fs), f"shaders/model.glsl {defines}")
        assert w.set("u_shading", 1) is True and prog["u_shading"].value == 1
        assert w.set("u_albedo", (0.25, 0.5, 1.0)) is True and prog["u_albedo"].value == pytest.approx((0.25, 0.5, 1.0))
        assert w.write("u_view_proj", bytes(64)) is True
        assert w.set("u_sh_irradiance", [(0.5, 0.5, 0.5)] * 9) is True
        # declared in include/sun.glsl, unused with SHADOW_SINGLE_TAP: the compiler drops it
        assert prog.get("u_shadow_radius", None) is None
        assert w.set("u_shadow_radius", 0.5) is False
        assert prog.get("u_thesis_k", None) is None  # declared, used only by reflective materials
        assert w.set("u_thesis_k", 0.25) is False
        with pytest.raises(KeyError, match=r"model\.glsl.*'u_albdo'.*did you mean u_albedo"):
            w.set("u_albdo", (1.0, 1.0, 1.0))
        with pytest.raises(KeyError, match="u_f0"):  # a mirror/glossy uniform: not in this variant
            w.set("u_f0", (0.04, 0.04, 0.04))
        with pytest.raises(KeyError, match="in_position"):  # an attribute is not a uniform
            w.set("in_position", 0.0)
    finally:
        prog.release()
