"""Attack corpus, part 1 (issue 14): bad option values, bad outputs and broken small files, run
in-process through ``relightviewer.cli.main``.  Every attack must end with exit status 2, one
error line and no traceback, leave no file behind and change no input (:meth:`Arena.assert_clean`).

Each case is ``(id, argv, match)``: ``argv`` names arena files as ``{name}`` (``{d}`` is the
arena folder), ``match`` a regular expression the error line must contain.
"""

from __future__ import annotations

import pytest
from attack_harness import Arena, attack_inprocess, unprivileged
from attack_harness import expand_argv as _argv

P, E = "{probe.hdr}", "{probe.exr}"
BRACKET = ["{exp_0.png}", "{exp_1.png}", "{exp_2.png}", "--times", "{times.txt}"]
FISH = ["{fish.png}", "{fish.png}"]

#: Item 3: a read-only output folder (played as user ``nobody`` when the tests run as root).
READONLY_CASES = [
    ("readonly-folder-exr", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/readonly/x.exr"], "not writable"),
    ("readonly-folder-png", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/readonly/x.png"], "not writable"),
    ("readonly-folder-tif", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/readonly/x.tif"], "not writable"),
    ("readonly-folder-json", ["probe", "diffuse", P, "--sh-out", "{d}/readonly/x.json"], "not writable"),
    ("readonly-folder-faces", ["probe", "convert", P, "--to", "faces", "-o", "{d}/readonly/f.hdr"], "not writable"),
]

CASES = [
    # --- item 6: two outputs on one path
    ("diffuse-o-equals-sh-out", ["probe", "diffuse", P, "-o", "{d}/x.hdr", "--sh-out", "{d}/x.hdr"], "two outputs"),
    ("sun-json-equals-o", ["probe", "sun", P, "--json", "{d}/x.json", "-o", "{d}/x.json"], "two outputs"),
    ("blend-out-equals-diffuse-out", ["probe", "blend", P, E, "-w", "0.5", "-o", "{d}/b.hdr",
                                      "--diffuse-out", "{d}/b.hdr"], "two outputs"),
    ("mirrorball-weight-out-equals-o", ["probe", "mirrorball", "{ball.png}", "-o", "{d}/m.hdr",
                                        "--weight-out", "{d}/m.hdr"], "two outputs"),
    ("merge-save-response-equals-o", ["hdr", "merge", *BRACKET, "-o", "{d}/r.hdr", "--save-response",
                                      "{d}/r.hdr"], "two outputs"),
    ("output-overwrites-input", ["probe", "convert", P, "--to", "latlong", "-o", P], "overwrite an input"),
    # --- item 5: a later output fails: nothing is left behind
    ("diffuse-sh-out-missing-folder", ["probe", "diffuse", P, "-o", "{d}/d.hdr", "--sh-out", "{d}/nodir/x.json"],
     "does not exist"),
    ("sun-o-missing-folder", ["probe", "sun", P, "--json", "{d}/s.json", "-o", "{d}/nodir/s.hdr"], "does not exist"),
    ("blend-sh-out-missing-folder", ["probe", "blend", P, E, "-w", "0.3", "-o", "{d}/b.hdr", "--sh-out",
                                     "{d}/nodir/b.json"], "does not exist"),
    ("mirrorball-weight-out-missing-folder", ["probe", "mirrorball", "{ball.png}", "-o", "{d}/m.hdr",
                                              "--weight-out", "{d}/nodir/w.png"], "does not exist"),
    ("response-plot-missing-folder", ["hdr", "response", *BRACKET, "-o", "{d}/c.csv", "--plot",
                                      "{d}/nodir/p.png"], "does not exist"),
    ("merge-save-response-missing-folder", ["hdr", "merge", *BRACKET, "-o", "{d}/r.hdr", "--save-response",
                                            "{d}/nodir/c.csv"], "does not exist"),
    ("faces-output-in-missing-folder", ["probe", "convert", P, "--to", "faces", "-o", "{d}/nodir/f.hdr"],
     "does not exist"),
    ("output-is-a-folder", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/readonly"], "folder"),
    ("unknown-output-suffix", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/x.xyz"], "unknown output format"),
    # --- item 2 (options): sizes over the memory budget
    ("convert-size-100000", ["probe", "convert", P, "--to", "latlong", "--size", "100000", "-o", "{d}/c.hdr"],
     "--size"),
    ("diffuse-size-100000", ["probe", "diffuse", P, "--size", "100000", "-o", "{d}/c.hdr"], "--size"),
    ("glossy-size-100000", ["probe", "glossy", P, "--size", "100000", "-o", "{d}/c.hdr"], "--size"),
    ("blend-size-100000", ["probe", "blend", P, E, "-w", "0.5", "--size", "100000", "--diffuse-out", "{d}/c.hdr"],
     "--size"),
    ("mirrorball-size-100000", ["probe", "mirrorball", "{ball.png}", "--size", "100000", "-o", "{d}/c.hdr"],
     "--size"),
    ("stitch-size-100000", ["probe", "stitch", *FISH, "--size", "100000", "-o", "{d}/c.hdr"], "--size"),
    ("convert-size-negative", ["probe", "convert", P, "--to", "latlong", "--size", "-3", "-o", "{d}/c.hdr"],
     "--size"),
    # --- item 10: silently accepted values
    ("exclude-color-300", ["hdr", "merge", *BRACKET, "--exclude-color", "300,0,0", "-o", "{d}/r.hdr"],
     "--exclude-color"),
    ("grey-patch-inverted", ["hdr", "merge", *BRACKET, "--grey-patch", "20,20,4,4", "-o", "{d}/r.hdr"],
     "--grey-patch"),
    ("grey-patch-outside", ["hdr", "merge", *BRACKET, "--grey-patch", "100,100,200,200", "-o", "{d}/r.hdr"],
     "--grey-patch"),
    ("samples-zero", ["hdr", "response", *BRACKET, "--samples", "0", "-o", "{d}/c.csv"], "--samples"),
    ("smoothness-nan", ["hdr", "response", *BRACKET, "--smoothness", "nan", "-o", "{d}/c.csv"], "--smoothness"),
    ("mirrorball-camera-nan", ["probe", "mirrorball", "{ball.png}", "{ball.png}", "--camera", "nan", "-o",
                               "{d}/m.hdr"], "--camera"),
    ("mirrorball-camera-negative", ["probe", "mirrorball", "{ball.png}", "{ball.png}", "--camera", "-5", "-o",
                                    "{d}/m.hdr"], "--camera"),
    ("mirrorball-blind-200", ["probe", "mirrorball", "{ball.png}", "--blind", "200", "-o", "{d}/m.hdr"], "--blind"),
    ("mirrorball-blind-nan", ["probe", "mirrorball", "{ball.png}", "--blind", "nan", "-o", "{d}/m.hdr"], "--blind"),
    ("mirrorball-angle-inf", ["probe", "mirrorball", "{ball.png}", "{ball.png}", "--angle", "inf", "-o",
                              "{d}/m.hdr"], "--angle"),
    ("mirrorball-circle-outside", ["probe", "mirrorball", "{ball.png}", "--circle", "500,500,10", "-o",
                                   "{d}/m.hdr"], "--circle"),
    ("stitch-circle-nan", ["probe", "stitch", *FISH, "--circle", "nan,20,18", "--circle", "20,20,18", "-o",
                           "{d}/s.hdr"], "--circle"),
    ("stitch-circle-outside", ["probe", "stitch", *FISH, "--circle", "900,20,18", "--circle", "20,20,18", "-o",
                               "{d}/s.hdr"], "--circle"),
    ("stitch-blend-nan", ["probe", "stitch", *FISH, "--blend", "nan", "-o", "{d}/s.hdr"], "--blend"),
    ("stitch-rim-margin-200", ["probe", "stitch", *FISH, "--rim-margin", "200", "-o", "{d}/s.hdr"], "--rim-margin"),
    ("stitch-fov-nan", ["probe", "stitch", *FISH, "--fov", "nan", "-o", "{d}/s.hdr"], "--fov"),
    ("stitch-back-rotate-bad", ["probe", "stitch", *FISH, "--back-rotate", "a,b", "-o", "{d}/s.hdr"],
     "--back-rotate"),
    ("convert-rotate-nan", ["probe", "convert", P, "--to", "latlong", "--rotate", "nan", "-o", "{d}/c.hdr"],
     "--rotate"),
    ("reflectance-workers-0", ["reflectance", "{photo.png}", "{photo.png}", "--workers", "0", "-o", "{d}/r.exr"],
     "--workers"),
    ("reflectance-rectify-1e9", ["reflectance", "{photo.png}", "{photo.png}", "--rectify",
                                 "0,0,1e9,0,1e9,1e9,0,1e9", "-o", "{d}/r.exr"], "--rectify|--size"),
    ("reflectance-samples-1000", ["reflectance", "{photo.png}", "{photo.png}", "--rectify",
                                  "0,0,31,0,31,23,0,23", "--samples", "1000", "-o", "{d}/r.exr"], "--samples"),
    ("reflectance-albedo-nan", ["reflectance", "{photo.png}", "{photo.png}", "--albedo", "nan", "-o", "{d}/r.exr"],
     "--albedo"),
    ("reflectance-percentile-200", ["reflectance", "{photo.png}", "{photo.png}", "--percentile", "200", "-o",
                                    "{d}/r.exr"], "--percentile"),
    ("sun-min-contrast-nan", ["probe", "sun", P, "--min-contrast", "nan", "--json", "{d}/s.json"],
     "--min-contrast"),
    ("diffuse-tolerance-inf", ["probe", "diffuse", P, "--tolerance", "inf", "-o", "{d}/d.hdr"], "--tolerance"),
    ("diffuse-order-huge", ["probe", "diffuse", P, "--method", "sh", "--order", "100000", "-o", "{d}/d.hdr"],
     "--order"),
    ("blend-weight-nan", ["probe", "blend", P, E, "-w", "nan", "-o", "{d}/b.hdr"], "weight|-w"),
    ("glossy-roughness-nan", ["probe", "glossy", P, "--roughness", "nan", "-o", "{d}/g.hdr"], "--roughness"),
    # --- item 13: messages
    ("exposure-time-1e-320", ["hdr", "merge", "{exp_0.png}", "{exp_1.png}", "{exp_2.png}", "--times",
                              "{tiny_times.txt}", "-o", "{d}/r.hdr"], "."),
]


#: Problems only the input's pixels show (progress lines may come before the error).
LATE = {"exclude-color-300", "grey-patch-outside"}


@pytest.fixture(scope="module")
def arena_factory(tmp_path_factory):
    def make():
        a = Arena(tmp_path_factory.mktemp("arena"))
        a.add("tiny_times.txt", "exp_0.png 1e-320\nexp_1.png 1/25\nexp_2.png 1/6\n")
        return a

    return make


@pytest.mark.parametrize("name, argv, match", CASES, ids=[c[0] for c in CASES])
def test_attack_is_refused_cleanly(arena_factory, capsys, name, argv, match):
    arena = arena_factory()
    outcome = attack_inprocess(_argv(arena, argv), capsys)
    arena.assert_clean(outcome, match, late=name in LATE)


def test_readonly_output_folder_is_refused_cleanly(capsys):
    with Arena.world() as arena:
        for _name, argv, match in READONLY_CASES:
            with unprivileged():
                outcome = attack_inprocess(_argv(arena, argv), capsys)
            arena.assert_clean(outcome, match)
