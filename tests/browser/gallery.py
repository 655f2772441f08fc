"""The screenshot gallery: a small copy of each notebook's screenshot under ``docs/gallery/``.

The browser test saves full-size PNGs under ``results/browser/`` (not committed) and a
downscaled JPEG of each here, committed so the README and docs/ can link the latest look of
the course.
"""

from __future__ import annotations

from pathlib import Path

from tests.browser.harness import REPO

GALLERY = REPO / "docs" / "gallery"
WIDTH = 800  # px; JupyterLab is shot at 1280 px wide (WebP keeps the set a few MB)


def add_to_gallery(png: Path) -> Path:
    from PIL import Image

    GALLERY.mkdir(parents=True, exist_ok=True)
    out = GALLERY / (png.stem + ".webp")
    with Image.open(png) as im:
        im = im.convert("RGB")
        if im.width > WIDTH:
            im = im.resize((WIDTH, round(im.height * WIDTH / im.width)), Image.LANCZOS)
        im.save(out, "WEBP", quality=65, method=6)
    write_index()
    return out


def write_index() -> None:
    """``docs/gallery/README.md``: every screenshot in the gallery, in course order."""
    lines = ["# The course in JupyterLab: the latest screenshots", "",
             "Made by the browser test (`pytest -m browser tests/browser -n 0`, see",
             "[docs/modes.md](../modes.md)): each notebook run in smoke mode in JupyterLab with",
             "chromium, its widgets moved, shot at 1280 px wide and downscaled to 800 px.",
             "Full-size PNGs are left in `results/browser/` by the test, not committed.", ""]
    for shot in sorted(GALLERY.glob("*.webp")):
        lines += [f"## {shot.stem}", "", f"![{shot.stem} in JupyterLab]({shot.name})", ""]
    (GALLERY / "README.md").write_text("\n".join(lines))
