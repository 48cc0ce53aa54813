"""`relightviewer view` with a corrupt probe or model on the command line (no display: the
offscreen picture mode) exits 2 with one line naming the file, and writes no picture (issue 14)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # one viewer start per case: 5-10 s each

NO_DISPLAY = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MODERNGL_WINDOW")}


@pytest.mark.parametrize("flag, name, data", [
    ("--probe", "broken.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 4\n\x01"),
    ("--model", "broken.obj", b"garbage\x00\x01\x02 not an obj\n"),
])  # fmt: skip
def test_a_corrupt_file_is_exit_2_and_no_picture(tmp_path, flag, name, data):
    bad = tmp_path / name
    bad.write_bytes(data)
    proc = subprocess.run([sys.executable, "-m", "relightviewer", "view", flag, str(bad)], capture_output=True,
                          text=True, timeout=180, env=NO_DISPLAY, cwd=tmp_path)  # fmt: skip
    if "EGL" in proc.stderr and proc.returncode != 2:
        pytest.skip(f"no headless GL here: {proc.stderr.strip()[-200:]}")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert errors and name in errors[0] and "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no relightviewer-view.png
