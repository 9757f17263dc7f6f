"""A tiny numpy rasteriser for the contact sheets of `make quality`: lines, discs, circles,
5x7 bitmap text, written as PNG with zlib (no imaging library needed).

``Canvas(width, height)`` holds an ``(H, W, 3)`` uint8 image; coordinates are pixels,
x to the right, y down.  Nothing here reads or writes outside the paths it is given.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

# 5x7 glyphs, one string of 7 rows of 5 bits ('#' on) per character; lower case is drawn
# as upper case.
_GLYPHS = {
    "A": " ### #   ##   #######   ##   ##   #", "B": "#### #   ##   ##### #   ##   ##### ",
    "C": " ### #   ##    #    #    #   # ### ", "D": "#### #   ##   ##   ##   ##   ##### ",
    "E": "######    #    #### #    #    #####", "F": "######    #    #### #    #    #    ",
    "G": " ### #   ##    # ####   ##   # ####", "H": "#   ##   ##   #######   ##   ##   #",
    "I": " ###   #    #    #    #    #   ### ", "J": "  ###   #    #    #    #    ## ##  ",
    "K": "#   ##  # # #  ##   # #  #  # #   #", "L": "#    #    #    #    #    #    #####",
    "M": "#   ### ### # ##   ##   ##   ##   #", "N": "#   ###  ## # ##  ###   ##   ##   #",
    "O": " ### #   ##   ##   ##   ##   # ### ", "P": "#### #   ##   ##### #    #    #    ",
    "Q": " ### #   ##   ##   ## # ##  #  ## #", "R": "#### #   ##   ##### # #  #  # #   #",
    "S": " ####    #     ###     #    #####  ", "T": "#####  #    #    #    #    #    #  ",
    "U": "#   ##   ##   ##   ##   ##   # ### ", "V": "#   ##   ##   ##   ##   # # #   #  ",
    "W": "#   ##   ##   ## # ## # ## # # # # ", "X": "#   ##   # # #   #   # # #   ##   #",
    "Y": "#   ##   # # #   #    #    #    #  ", "Z": "#####    #   #   #   #   #    #####",
    "0": " ### #   ##  ### # ###  ##   # ### ", "1": "  #   ##    #    #    #    #   ### ",
    "2": " ### #   #    #  ##  #   #    #####", "3": " ### #   #    #  ##     ##   # ### ",
    "4": "   #   ##  # # #  #  #####   #    #", "5": "######    ####     #    ##   # ### ",
    "6": "  ##  #   #    #### #   ##   # ### ", "7": "#####    #   #   #    #    #    #  ",
    "8": " ### #   ##   # ### #   ##   # ### ", "9": " ### #   ##   # ####    #   #  ##  ",
    " ": "                                   ", "_": "                              #####",
    "-": "               ###                 ", "+": "       #    #  #####  #    #       ",
    ".": "                              ##   ", ":": "      ##        ##        ##       ",
    "/": "    #   #    #   #   #    #   #    ", "(": "   #   #   #    #    #     #     # ",
    ")": " #     #     #    #    #   #   #   ", "%": "##   ##  #   #   #   #   #  ##   ##",
    "=": "          #####     #####          ", "x": "     #   # # #   #   # # #   #     ",
    ",": "                         ##   #  # ", "'": "  #    #   #                       ",
    "?": " ### #   #    #   #   #          # ", "<": "   #   #   #   #     #     #     # ",
    ">": " #     #     #     #   #   #   #   ", "|": "  #    #    #    #    #    #    #  ",
}


class Canvas:
    """An RGB image to draw on (white background)."""

    def __init__(self, width: int, height: int, background=(255, 255, 255)):
        self.img = np.empty((int(height), int(width), 3), dtype=np.uint8)
        self.img[:] = background

    def disc(self, x: float, y: float, r: float, colour) -> None:
        """A filled disc of radius ``r`` pixels."""
        h, w, _ = self.img.shape
        x0, x1 = max(0, int(x - r)), min(w, int(x + r) + 2)
        y0, y1 = max(0, int(y - r)), min(h, int(y + r) + 2)
        if x0 >= x1 or y0 >= y1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1]
        mask = (xx - x) ** 2 + (yy - y) ** 2 <= r * r
        self.img[y0:y1, x0:x1][mask] = colour

    def line(self, a, b, colour, width: float = 1.5) -> None:
        """A line from ``a`` to ``b`` (pixel points) ``width`` pixels thick."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            return
        h, w, _ = self.img.shape
        r = max(0.5, width / 2.0)
        x0, x1 = max(0, int(min(a[0], b[0]) - r)), min(w, int(max(a[0], b[0]) + r) + 2)
        y0, y1 = max(0, int(min(a[1], b[1]) - r)), min(h, int(max(a[1], b[1]) + r) + 2)
        if x0 >= x1 or y0 >= y1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1]
        p = np.stack([xx, yy], axis=-1).astype(float) - a
        ab = b - a
        t = np.clip((p @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        d = np.linalg.norm(p - t[..., None] * ab, axis=-1)
        self.img[y0:y1, x0:x1][d <= r] = colour

    def circle(self, x: float, y: float, r: float, colour, width: float = 1.0) -> None:
        """An outlined circle."""
        n = max(12, int(2 * np.pi * r / 2))
        t = np.linspace(0.0, 2 * np.pi, n + 1)
        pts = np.stack([x + r * np.cos(t), y + r * np.sin(t)], axis=1)
        for p, q in zip(pts[:-1], pts[1:]):
            self.line(p, q, colour, width)

    def rect(self, x0: int, y0: int, x1: int, y1: int, colour) -> None:
        """A filled rectangle (clipped)."""
        h, w, _ = self.img.shape
        self.img[max(0, y0):min(h, y1), max(0, x0):min(w, x1)] = colour

    def text(self, x: int, y: int, s: str, colour=(0, 0, 0), scale: int = 1) -> None:
        """``s`` in the 5x7 font, top left at ``(x, y)``, each font pixel ``scale`` pixels."""
        for k, ch in enumerate(str(s)):
            g = _GLYPHS.get(ch, _GLYPHS.get(ch.upper(), _GLYPHS["?"]))
            bits = np.array([c == "#" for c in g]).reshape(7, 5)
            for r, c in zip(*np.nonzero(bits)):
                px = x + (k * 6 + c) * scale
                py = y + r * scale
                self.rect(px, py, px + scale, py + scale, colour)

    def save_png(self, path) -> Path:
        """Write the image as an 8-bit RGB PNG; returns the path."""
        path = Path(path)
        h, w, _ = self.img.shape
        raw = b"".join(b"\x00" + self.img[r].tobytes() for r in range(h))

        def chunk(kind: bytes, data: bytes) -> bytes:
            return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

        png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
        path.write_bytes(png)
        return path
