"""Regenerate benchmarks/README.md: the goal summary plus every area's latest output.

Run: .venv/bin/python benchmarks/collect.py
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
AREAS = ["imageio", "hdr", "probe", "envmap", "memory", "diffuse", "reflectance", "render", "gui", "lighting", "assets",
         "reference"]


def main() -> None:
    parts = [(HERE / "summary.md").read_text(encoding="utf-8").rstrip() + "\n"]
    for area in AREAS:
        path = HERE / f"{area}.md"
        if not path.exists():
            continue
        text = path.read_text(encoding="utf-8").rstrip()
        # Demote the area's own headings by one level under its section.
        text = "\n".join(("#" + line) if line.startswith("#") else line for line in text.splitlines())
        parts.append(f"\n---\n\n<!-- from benchmarks/{area}.md -->\n{text}\n")
    (HERE / "README.md").write_text("".join(parts), encoding="utf-8")


if __name__ == "__main__":
    main()
