"""Real key and pointer events (xdotool) in the real viewer window under Xvfb, in a subprocess.

A driver child runs under ``xvfb-run``: it starts ``relightviewer view --script`` (the script
opens a dialog, reports, and waits for the driver's go-files between the steps) and sends X
events with xdotool in between: text typed right after a dialog opens, Esc with a dialog open,
Esc with none, the pointer over the view and a real click on "save screenshot", H (the shortcut
overlay) and 3 (the top view), Ctrl+Q with
unsaved changes (the confirmation) and Ctrl+Q again (quits, exit 0, before the script's timeout).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

pytestmark = [pytest.mark.window, pytest.mark.slow]  # a real window under Xvfb (6-10 s)

SIZE = (1280, 760)

DRIVER = textwrap.dedent(
    r"""
    import json, os, subprocess, sys, time
    from pathlib import Path

    d = Path(sys.argv[1])
    size = sys.argv[2]
    viewer = subprocess.Popen([sys.executable, "-m", "relightviewer", "view", "--size", size, "--script",
                               str(d / "script.json"), "--no-vsync", "--exposure", "0"], cwd=d,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = []

    def fail(why):
        viewer.kill()
        out, err = viewer.communicate()
        print(json.dumps({"error": why, "log": log, "stderr": err[-3000:]}))
        sys.exit(0)

    def wait_for(name, timeout=60):
        path = d / name
        end = time.monotonic() + timeout
        while not path.exists():
            if viewer.poll() is not None:
                fail(f"viewer exited ({viewer.returncode}) before {name}")
            if time.monotonic() > end:
                fail(f"no {name} after {timeout} s")
            time.sleep(0.05)
        time.sleep(0.05)  # written in one call; let it land
        return json.loads(path.read_text())

    def xdo(*args):
        log.append(" ".join(args))
        return subprocess.run(["xdotool", *args], check=True, capture_output=True, text=True).stdout

    def go(n):
        (d / f"go{n}").write_text("")

    r0 = wait_for("r0.json")
    wid = xdo("search", "--sync", "--name", "relightviewer").split()[0]
    xdo("mousemove", "--window", wid, "700", "400")  # into the window: it gets the keys (PointerRoot)
    try:
        xdo("windowfocus", wid)
    except subprocess.CalledProcessError:
        pass  # no window manager may refuse; the pointer gives the focus
    xdo("type", "--delay", "20", "abc")
    go(1)
    wait_for("r1.json")
    xdo("key", "Escape")
    go(2)
    wait_for("r2.json")
    xdo("key", "Escape")
    xdo("mousemove", "--window", wid, "20", "300")  # over the panel: no readout
    go(3)
    wait_for("r3.json")
    xdo("mousemove", "--window", wid, "700", "300")  # over the 3D view: the readout shows its values
    go(4)
    r4 = wait_for("r4.json")
    x0, y0, x1, y1 = r4["ui_rects"]["screenshot"]
    xdo("mousemove", "--window", wid, str(round((x0 + x1) / 2)), str(round((y0 + y1) / 2)))
    xdo("click", "1")
    go(5)
    wait_for("r5.json")
    xdo("mousemove", "--window", wid, "700", "300")  # keys for the view: not over a panel field
    xdo("key", "h")
    xdo("key", "3")
    go(6)
    wait_for("r6.json")
    xdo("key", "ctrl+q")
    go(7)
    wait_for("r7.json")
    xdo("key", "ctrl+q")
    try:
        out, err = viewer.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        fail("still running 30 s after the second Ctrl+Q")
    print(json.dumps({"returncode": viewer.returncode, "stderr": err[-3000:], "log": log}))
    """
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    for tool in ("xvfb-run", "xdotool"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} is not installed (apt-get install xvfb xdotool); this test sends real X events")
    d = tmp_path_factory.mktemp("window_keys")
    f = str(d)
    settle = {"wait": 10}
    steps = [
        {"wait": 3},
        {"wait_jobs": 30},
        {"call": ["open_dialog", "open_probe"]},
        {"wait": 2},
        {"report": f"{f}/r0.json"},  # the dialog is open: the driver types "abc" at once
        {"wait_file": f"{f}/go1"}, settle,
        {"report": f"{f}/r1.json"},  # then Esc
        {"wait_file": f"{f}/go2"}, settle,
        {"report": f"{f}/r2.json"},  # then Esc with no dialog
        {"wait_file": f"{f}/go3"}, settle,
        {"report": f"{f}/r3.json"},  # then the pointer onto the view
        {"wait_file": f"{f}/go4"}, settle,
        {"report": f"{f}/r4.json"},  # then a real click on "save screenshot" (pointer over the panel)
        {"wait_file": f"{f}/go5"}, settle, {"wait_jobs": 20}, {"wait": 2},
        {"call": ["materials.apply_preset", 0, "polished metal (mirror)"]},
        {"wait": 2},
        {"report": f"{f}/r5.json"},  # unsaved changes: then H and 3 (top view)
        {"wait_file": f"{f}/go6"}, settle,
        {"close_window": True}, {"wait": 3},  # the window's close button: asks, like Ctrl+Q
        {"report": f"{f}/r6.json"},
        {"call": ["close_dialog"]}, {"wait": 2},  # then Ctrl+Q
        {"wait_file": f"{f}/go7"}, settle,
        {"report": f"{f}/r7.json"},  # the question; then Ctrl+Q again quits
        {"wait_file": f"{f}/never"},  # only the timeout ends this: exit 1 unless Ctrl+Q quit
    ]
    (d / "script.json").write_text(json.dumps({"timeout": 80, "steps": steps}))
    env = {k: v for k, v in os.environ.items() if k != "MODERNGL_WINDOW"}
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", sys.executable, "-c", DRIVER, f,
                           f"{SIZE[0]}x{SIZE[1]}"], capture_output=True, text=True, timeout=150, env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "error" not in result, result
    reports = {i: json.loads((d / f"r{i}.json").read_text()) for i in range(8)}
    return d, reports, result


def test_esc_with_a_dialog_open_closes_only_the_dialog(run):
    _, r, _ = run
    assert r[0]["dialog"]["kind"] == "open_probe"
    assert r[1]["dialog"]["kind"] == "open_probe"
    assert r[2]["dialog"] is None  # closed by the real Esc ...
    assert not r[2]["quit_requested"]  # ... and the app is alive (it wrote r2 and later reports)


def test_text_typed_right_after_the_dialog_opens_lands_in_its_field(run):
    _, r, _ = run
    assert r[0]["dialog"]["fields"]["path"] == ""
    assert r[1]["dialog"]["fields"]["path"] == "abc"  # real X key events, no click first


def test_esc_without_a_dialog_leaves_the_app_alive(run):
    _, r, _ = run
    assert r[3]["dialog"] is None and not r[3]["quit_requested"]
    assert r[3]["frames"] > r[2]["frames"]


def test_save_screenshot_hit_where_it_was_with_the_pointer_over_the_view(run):
    d, r, _ = run
    assert r[4]["readout"] is not None  # the pointer was over the view: the readout showed values
    assert r[3]["readout"] is None  # ... and before that it was not
    assert r[4]["ui_rects"]["screenshot"] == r[3]["ui_rects"]["screenshot"]  # the button did not move
    assert r[5]["ui_rects"]["screenshot"] == r[4]["ui_rects"]["screenshot"]
    assert (d / "screenshot.png").is_file(), r[5]["messages"]  # the real click hit it
    assert any("screenshot written" in t for _, t in r[5]["messages"])


def test_h_shows_the_shortcuts_and_3_is_the_top_view(run):
    _, r, _ = run
    assert not r[5]["show_shortcuts"] and r[6]["show_shortcuts"]
    assert "shortcuts" in r[6]["ui_rects"]
    assert r[6]["camera"]["elevation"] == pytest.approx(89.0) and r[5]["camera"]["elevation"] < 80
    assert r[6]["frame_ms"] is not None and r[6]["frame_ms"] > 0  # the frame-time readout


def test_close_button_asks_with_unsaved_changes(run):
    _, r, _ = run
    assert r[6]["dialog"]["kind"] == "quit" and not r[6]["quit_requested"]
    assert r[7]["frames"] > r[6]["frames"]  # the window stayed open and kept drawing


def test_ctrl_q_asks_with_unsaved_changes_then_quits(run):
    _, r, result = run
    assert r[5]["unsaved"] and r[5]["dialog"] is None
    assert r[7]["dialog"]["kind"] == "quit" and not r[7]["quit_requested"]
    assert result["returncode"] == 0, result["stderr"]  # the second Ctrl+Q quit, not the timeout
    assert "timed out" not in result["stderr"]
