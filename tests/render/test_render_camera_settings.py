"""OrbitCamera, RenderSettings and the shader preprocessor (no GL needed)."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.lighting.probes import yaw_matrix
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.shaders import ShaderSourceError, expand_includes, program_sources


def _project(cam, p, w, h):
    q = cam.view_projection(w / h).astype(np.float64) @ np.append(p, 1.0)
    ndc = q[:3] / q[3]
    return (ndc[0] + 1) / 2 * w, (1 - ndc[1]) / 2 * h, ndc[2]


def test_default_pose_looks_along_minus_z():
    cam = OrbitCamera(azimuth=0.0, elevation=0.0, distance=10.0, target=(0, 0, 0))
    np.testing.assert_allclose(cam.eye(), [0, 0, 10])
    right, up, forward = cam.basis()
    np.testing.assert_allclose(forward, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(right, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(up, [0, 1, 0], atol=1e-12)
    cam.azimuth = 90.0
    np.testing.assert_allclose(cam.eye(), [10, 0, 0], atol=1e-9)


@pytest.mark.parametrize("pose", [(0, 0, 5, 50), (123, 40, 2.5, 30), (-80, -70, 40, 90)])
def test_rays_and_matrices_agree(pose):
    az, el, dist, fov = pose
    cam = OrbitCamera(azimuth=az, elevation=el, distance=dist, target=(1, 2, 3), fov_y=fov)
    w, h = 320, 200
    for x, y in [(160, 100), (0.5, 0.5), (300.25, 10.75)]:
        origin, d = cam.ray(x, y, w, h)
        px, py, z = _project(cam, origin + 7.0 * d, w, h)
        assert px == pytest.approx(x, abs=1e-3) and py == pytest.approx(y, abs=1e-3)
        assert -1 < z < 1
    px, py, _ = _project(cam, cam.target, w, h)
    assert (px, py) == pytest.approx((160, 100), abs=1e-3)
    np.testing.assert_allclose(cam.view_projection(1.6), cam.projection_matrix(1.6) @ cam.view_matrix(), atol=1e-5)


def test_orbit_zoom_pan_reset():
    cam = OrbitCamera(azimuth=0.0, elevation=0.0, distance=10.0, target=(0, 0, 0))
    cam.orbit(100, 0)
    assert cam.azimuth == pytest.approx(-30.0)
    cam.orbit(0, 1000)
    assert cam.elevation == cam.max_elevation
    cam.zoom(1)
    assert cam.distance == pytest.approx(9.0)
    cam.zoom(-1000)
    assert cam.distance == cam.max_distance
    cam.reset()
    # pan: the target point follows the cursor — a point under the cursor stays under it
    w, h = 400, 300
    before = _project(cam, np.zeros(3), w, h)
    cam.pan(40, -25, viewport_height=h)
    after = _project(cam, np.zeros(3), w, h)
    assert after[0] - before[0] == pytest.approx(40, abs=1e-6)
    assert after[1] - before[1] == pytest.approx(-25, abs=1e-6)
    cam.reset()
    np.testing.assert_allclose(cam.target, 0)
    assert (cam.azimuth, cam.elevation, cam.distance) == (0.0, 0.0, 10.0)


def test_frame_fits_the_box():
    cam = OrbitCamera(fov_y=40.0)
    cam.frame((-8, 0, -5), (8, 7, 5))
    w, h = 160, 160
    for corner in np.array(np.meshgrid([-8, 8], [0, 7], [-5, 5])).T.reshape(-1, 3):
        x, y, _ = _project(cam, corner.astype(float), w, h)
        assert 0 <= x <= w and 0 <= y <= h


def test_settings_validate():
    s = RenderSettings()
    assert s.validate() is s
    for bad in [dict(gamma=0), dict(gamma=-1), dict(exposure=float("nan")), dict(tonemap="filmic"),
                dict(shading="pbr"), dict(wall_mode="photo"), dict(material_override="metal"),
                dict(env_yaw=float("inf")), dict(background_color=(0, 0))]:
        with pytest.raises(ValueError, match=next(iter(bad))):
            RenderSettings(**bad).validate()
    assert s.copy(exposure=3).exposure == 3 and s.exposure == 0
    assert RenderSettings(**s.to_dict()) == s


def test_settings_module_has_no_gl_import():
    import subprocess
    import sys

    code = ("import sys, relightviewer.render.settings, relightviewer.render.camera;"
            "sys.exit(int('moderngl' in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_yaw_matrix_turns_the_environment():
    # +90° yaw is a right-handed turn about +Y (counter-clockwise seen from above): what the
    # probe had at -Z appears at world -X
    r = yaw_matrix(90.0).astype(np.float64)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-7)
    np.testing.assert_allclose(r @ [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], atol=1e-7)


def test_includes_and_defines(tmp_path):
    (tmp_path / "inc").mkdir()
    (tmp_path / "inc" / "a.glsl").write_text('#include "inc/b.glsl"\nfloat a() { return b(); }\n')
    (tmp_path / "inc" / "b.glsl").write_text("float b() { return 1.0; }\n")
    (tmp_path / "p.glsl").write_text(
        '// header\n#version 330 core\n#include "inc/a.glsl"\n#include "inc/b.glsl"\n'
        "#if defined VERTEX_SHADER\nvoid main() {}\n#elif defined FRAGMENT_SHADER\nvoid main() {}\n#endif\n"
    )
    vs, fs, files = program_sources("p.glsl", {"MATERIAL_GLASS": None, "N": 3}, root=tmp_path)
    assert [f.name for f in files] == ["p.glsl", "a.glsl", "b.glsl"]
    assert vs.count("float b()") == 1 and fs.count("float a()") == 1
    lines = vs.splitlines()
    v = next(i for i, line in enumerate(lines) if line.startswith("#version"))
    assert lines[v + 1] == "#define VERTEX_SHADER"
    assert "#define MATERIAL_GLASS" in lines and "#define N 3" in lines
    assert "#define FRAGMENT_SHADER" in fs.splitlines()
    (tmp_path / "bad.glsl").write_text('#version 330\n#include "inc/missing.glsl"\n')
    with pytest.raises(ShaderSourceError, match="missing.glsl"):
        expand_includes(tmp_path / "bad.glsl", tmp_path)
    (tmp_path / "noversion.glsl").write_text("void main() {}\n")
    with pytest.raises(ShaderSourceError, match="#version"):
        program_sources("noversion.glsl", root=tmp_path)
    (tmp_path / "escape.glsl").write_text('#version 330\n#include "../x.glsl"\n')
    with pytest.raises(ShaderSourceError, match="leaves"):
        program_sources("escape.glsl", root=tmp_path)


def test_project_shaders_preprocess():
    for name in ("model.glsl", "background.glsl", "tonemap.glsl"):
        vs, fs, files = program_sources(name)
        assert "#include" not in vs and "#include" not in fs
        assert vs.lstrip().startswith("//") or vs.lstrip().startswith("#version")


def test_shader_sh_basis_is_the_projects():
    """shaders/include/sh_basis.glsl (the one GLSL basis, used by sh.glsl and occlusion.glsl)
    is the diffuse module's basis (Python's one SH basis, :func:`relightviewer.diffuse.sh.sh_basis`;
    its order-2 constants are SH9_BASIS_CONSTANTS)."""
    import re

    from relightviewer.diffuse.sh import SH9_BASIS_CONSTANTS, sh_basis
    from relightviewer.render.shaders import expand_includes
    from relightviewer.resources import shader_dir

    rng = np.random.default_rng(1)
    d = rng.standard_normal((200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    x, y, z = d.T
    monomials = np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], axis=1)
    np.testing.assert_allclose(sh_basis(d, 2), monomials * SH9_BASIS_CONSTANTS, atol=1e-12)
    glsl = expand_includes(shader_dir() / "include" / "sh.glsl", shader_dir())
    assert "sh9_basis(n, y)" in glsl  # sh.glsl evaluates through the one basis
    found = [float(v) for v in re.findall(r"y\[\d\]\s*=\s*([0-9.]+)", glsl)]
    np.testing.assert_allclose(found, SH9_BASIS_CONSTANTS, rtol=1e-12)


def test_an_edited_include_is_expanded_again(tmp_path):
    """The expanded source is remembered per file, but an edit to any included file is seen."""
    import os

    (tmp_path / "inc.glsl").write_text("float k() { return 1.0; }\n")
    (tmp_path / "p.glsl").write_text('#version 330\n#include "inc.glsl"\nvoid main() {}\n')
    vs, _, _ = program_sources("p.glsl", root=tmp_path)
    assert "return 1.0" in vs and program_sources("p.glsl", root=tmp_path)[0] == vs
    (tmp_path / "inc.glsl").write_text("float k() { return 2.0; }\n")
    stat = (tmp_path / "inc.glsl").stat()
    os.utime(tmp_path / "inc.glsl", ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # a coarse clock
    vs2, _, files = program_sources("p.glsl", root=tmp_path)
    assert "return 2.0" in vs2 and "return 1.0" not in vs2
    assert [f.name for f in files] == ["p.glsl", "inc.glsl"]
    (tmp_path / "inc.glsl").unlink()
    with pytest.raises(ShaderSourceError, match="inc.glsl"):
        program_sources("p.glsl", root=tmp_path)
