"""A 5x7 bitmap font for the on-screen readout (shading mode name and frame time): glyphs as
strings, an atlas, quad layout.

Digits, lowercase a-z and the punctuation a readout needs; any other character is an error, not
a blank. Lowercase letters sit on the x-height rows 2..6 with ascenders from row 0; there are no
descender rows, so g, j, p, q and y end on the baseline row (as "p" always has).
"""

from __future__ import annotations

import numpy as np

GLYPH_W, GLYPH_H = 5, 7  # ink, texels
CELL_W, CELL_H = 6, 9  # ink + one column of spacing, one row above and below

_GLYPHS = {
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "##### ...#. ..#.. ...#. ....# #...# .###.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": "..##. .#... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ...#. .##..",
    ".": "..... ..... ..... ..... ..... .##.. .##..",
    ":": "..... .##.. .##.. ..... .##.. .##.. .....",
    "-": "..... ..... ..... ##### ..... ..... .....",
    "+": "..... ..#.. ..#.. ##### ..#.. ..#.. .....",
    "(": "...#. ..#.. .#... .#... .#... ..#.. ...#.",
    ")": ".#... ..#.. ...#. ...#. ...#. ..#.. .#...",
    "/": "..... ....# ...#. ..#.. .#... #.... .....",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "b": "#.... #.... #.##. ##..# #...# #...# ####.",
    "c": "..... ..... .###. #.... #.... #...# .###.",
    "d": "....# ....# .##.# #..## #...# #...# .####",
    "e": "..... ..... .###. #...# ##### #.... .###.",
    "f": "..##. .#..# .#... ###.. .#... .#... .#...",
    "g": "..... ..... .#### #...# .#### ....# .###.",
    "h": "#.... #.... #.##. ##..# #...# #...# #...#",
    "i": "..#.. ..... .##.. ..#.. ..#.. ..#.. .###.",
    "j": "...#. ..... ..##. ...#. ...#. #..#. .##..",
    "k": "#.... #.... #..#. #.#.. ##... #.#.. #..#.",
    "l": ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "m": "..... ..... ##.#. #.#.# #.#.# #...# #...#",
    "n": "..... ..... #.##. ##..# #...# #...# #...#",
    "o": "..... ..... .###. #...# #...# #...# .###.",
    "p": "..... ..... ####. #...# ####. #.... #....",
    "q": "..... ..... .#### #...# .#### ....# ....#",
    "r": "..... ..... #.##. ##..# #.... #.... #....",
    "s": "..... ..... .#### #.... .###. ....# ####.",
    "t": ".#... .#... ###.. .#... .#... .#..# ..##.",
    "u": "..... ..... #...# #...# #...# #..## .##.#",
    "v": "..... ..... #...# #...# #...# .#.#. ..#..",
    "w": "..... ..... #...# #...# #.#.# #.#.# .#.#.",
    "x": "..... ..... #...# .#.#. ..#.. .#.#. #...#",
    "y": "..... ..... #...# #...# .#### ....# .###.",
    "z": "..... ..... ##### ...#. ..#.. .#... #####",
    " ": "..... ..... ..... ..... ..... ..... .....",
}
CHARS = "".join(_GLYPHS)


def atlas() -> np.ndarray:
    """(CELL_H, CELL_W * len(CHARS)) uint8, 255 = ink, row 0 = top; glyph i in cell i."""
    out = np.zeros((CELL_H, CELL_W * len(CHARS)), np.uint8)
    for i, rows in enumerate(_GLYPHS.values()):
        bits = np.array([[c == "#" for c in row] for row in rows.split()], bool)
        out[1 : 1 + GLYPH_H, i * CELL_W : i * CELL_W + GLYPH_W] = bits * 255
    return out


def layout(text: str, x: float, y: float, scale: int) -> np.ndarray:
    """Two triangles per character -> (6 * len(text), 4) float32 rows (px, py, u, v).

    (px, py) are pixels from the top-left corner, y down; (u, v) atlas texel coordinates.
    """
    quads = []
    for i, ch in enumerate(text):
        k = CHARS.find(ch)
        if k < 0:
            raise ValueError(f"character {ch!r} is not in the overlay font ({CHARS!r})")
        x0, x1 = x + i * CELL_W * scale, x + (i + 1) * CELL_W * scale
        y0, y1 = y, y + CELL_H * scale
        u0, u1 = k * CELL_W, (k + 1) * CELL_W
        corners = [(x0, y0, u0, 0), (x1, y0, u1, 0), (x1, y1, u1, CELL_H),
                   (x0, y0, u0, 0), (x1, y1, u1, CELL_H), (x0, y1, u0, CELL_H)]
        quads.extend(corners)
    return np.array(quads, np.float32).reshape(-1, 4)
