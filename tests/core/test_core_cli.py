"""The command-line front door, packaging, import hygiene and lint."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from relightviewer import cli
from relightviewer.errors import InputError

ROOT = Path(__file__).resolve().parents[2]


def _run(*args, **kw):
    return subprocess.run([sys.executable, "-m", "relightviewer", *args], capture_output=True, text=True, **kw)


def test_help_lists_exactly_the_existing_subcommands():
    out = _run("--help")
    assert out.returncode == 0
    for name in cli.COMMAND_ORDER:
        exists = importlib.util.find_spec(f"relightviewer.commands.{name}") is not None
        listed = f"\n    {name} " in out.stdout or f"\n    {name}\n" in out.stdout
        assert listed == exists, (name, out.stdout)


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_every_subcommand_has_help():
    for name in cli.available_commands():
        out = _run(name, "--help")
        assert out.returncode == 0, (name, out.stderr)
        assert "usage: relightviewer " + name in out.stdout


def test_user_error_is_one_line_and_status_2(monkeypatch, capsys):
    def boom(args):
        raise InputError("photo.png: no such file")

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    name = cli.available_commands()[0]
    sub.choices[name].set_defaults(_run=boom)
    monkeypatch.setattr(cli, "build_parser", lambda command=None: parser)
    status = cli.main([name])
    err = capsys.readouterr().err
    assert status == 2
    assert err.strip() == f"relightviewer {name}: error: photo.png: no such file"


def test_version():
    out = _run("--version")
    assert out.returncode == 0 and out.stdout.startswith("relightviewer ")


def test_offline_modules_do_not_import_gl_or_gui():
    code = (
        "import sys, relightviewer.cli, relightviewer.imageio, relightviewer.probe.layouts;"
        "import importlib;"
        "[importlib.import_module(m) for m in "
        "('relightviewer.hdr','relightviewer.diffuse','relightviewer.intrinsic','relightviewer.synth') "
        "if importlib.util.find_spec(m)];"
        "relightviewer.cli.build_parser();"
        "gui=('moderngl','moderngl_window','imgui_bundle','glfw','pyglet');"
        "bad=[m for m in sys.modules if m.split('.')[0] in gui];"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"GL/GUI packages imported by offline code: {out.stdout}"


@pytest.mark.slow
def test_wheel_ships_shaders_and_assets(tmp_path):
    """shaders/ and assets/ travel inside the wheel as relightviewer._shaders / _assets."""
    import zipfile

    if shutil.which("git") is None:
        pytest.skip("git missing")
    out = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path),
         str(ROOT)],
        capture_output=True,
        text=True,
    )
    if out.returncode != 0 and "setuptools" in out.stderr:
        pytest.skip("setuptools not available for a no-isolation build")
    assert out.returncode == 0, out.stderr
    wheel = next(tmp_path.glob("relightviewer-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    shaders = [n for n in names if n.startswith("relightviewer/_shaders/")]
    assets = [n for n in names if n.startswith("relightviewer/_assets/")]
    expected_shaders = [p for p in (ROOT / "shaders").rglob("*.glsl")]
    assert len(shaders) >= len(expected_shaders)
    expected_assets = [p for p in (ROOT / "assets").rglob("*") if p.is_file() and p.name != ".keep"]
    assert len([a for a in assets if not a.endswith(".keep")]) >= len(expected_assets)


def test_ruff_lint_is_clean():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff not installed (pip install -e '.[test]')")
    out = subprocess.run([ruff, "check", "--quiet", str(ROOT)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_help_does_not_import_scipy_or_gl():
    """``relightviewer --help`` stays fast: building the parser imports no scipy, GL or GUI package."""
    code = (
        "import sys, relightviewer.cli as c; c.build_parser();"
        "heavy=('scipy','moderngl','moderngl_window','imgui_bundle','trimesh','cv2','OpenEXR');"
        "print(','.join(sorted({m.split('.')[0] for m in sys.modules if m.split('.')[0] in heavy})))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"imported while building the parser: {out.stdout}"


def test_probe_verb_errors_name_the_verb(tmp_path):
    if importlib.util.find_spec("relightviewer.commands.probe_diffuse") is None:
        pytest.skip("probe diffuse not present")
    out = _run("probe", "diffuse", str(tmp_path / "missing.hdr"), "-o", str(tmp_path / "d.hdr"))
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1].startswith("relightviewer probe diffuse: error: ")
    assert "missing.hdr" in out.stderr and "Traceback" not in out.stderr
