#!/usr/bin/python3
"""Checks what `triax plot` / `triax report` wrote, independently of the scripts that wrote it:
every PNG decodes to a non-empty image, every SVG parses as XML with an <svg> root, the HTML parses,
embeds each listed figure (the embedded bytes equal the PNG file) and references every one.

usage: check_report.py FIGURES_DIR [REPORT.html] [--expect N]   (exit status 0 when all holds)
"""
import base64
import html.parser
import json
import os
import sys
import xml.etree.ElementTree as ElementTree

import matplotlib.image


class Images(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.tags = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "img":
            self.images.append(dict(attrs))


def fail(message):
    print("check_report:", message)
    sys.exit(1)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--expect")]
    expect = next((int(a.split("=")[1]) for a in sys.argv[1:] if a.startswith("--expect=")), 1)
    folder = args[0]
    with open(os.path.join(folder, "figures.json")) as f:
        figures = [m for m in json.load(f)["figures"] if "png" in m]
    if len(figures) < expect:
        fail(f"{len(figures)} figures drawn, expected at least {expect}")
    for item in figures:
        image = matplotlib.image.imread(os.path.join(folder, item["png"]))
        if image.ndim != 3 or image.shape[0] < 100 or image.shape[1] < 100:
            fail(f"{item['png']}: decoded to shape {image.shape}")
        if float(image[..., :3].std()) == 0.0:
            fail(f"{item['png']}: a blank image")
        root = ElementTree.parse(os.path.join(folder, item["svg"])).getroot()
        if not root.tag.endswith("svg"):
            fail(f"{item['svg']}: root element {root.tag}")
    if len(args) > 1:
        parser = Images()
        with open(args[1], encoding="utf-8") as f:
            parser.feed(f.read())
        parser.close()
        if "html" not in parser.tags or "table" not in parser.tags:
            fail("the report has no html or table element")
        embedded = {img.get("data-file"): img.get("src", "") for img in parser.images}
        for item in figures:
            src = embedded.get(item["png"])
            if src is None:
                fail(f"the report does not reference {item['png']}")
            prefix = "data:image/png;base64,"
            if not src.startswith(prefix):
                fail(f"{item['png']} is not embedded")
            with open(os.path.join(folder, item["png"]), "rb") as f:
                if base64.b64decode(src[len(prefix):]) != f.read():
                    fail(f"the embedded {item['png']} differs from the file")
    print(f"check_report: {len(figures)} figures valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
