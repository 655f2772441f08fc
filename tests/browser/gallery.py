"""The screenshot gallery: a small copy of each notebook's screenshot under ``docs/gallery/``.

The browser test saves full-size PNGs under ``results/browser/`` (not committed) and a
downscaled JPEG of each here, committed so the README can link the latest look of the course.
"""

from __future__ import annotations

from pathlib import Path

from tests.browser.harness import REPO

GALLERY = REPO / "docs" / "gallery"
WIDTH = 900  # px; JupyterLab is shot at 1280 px wide


def add_to_gallery(png: Path) -> Path:
    from PIL import Image

    GALLERY.mkdir(parents=True, exist_ok=True)
    out = GALLERY / (png.stem + ".jpg")
    with Image.open(png) as im:
        im = im.convert("RGB")
        if im.width > WIDTH:
            im = im.resize((WIDTH, round(im.height * WIDTH / im.width)), Image.LANCZOS)
        im.save(out, "JPEG", quality=70, optimize=True, progressive=True)
    return out
