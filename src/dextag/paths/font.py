"""A small single-stroke font: A–Z and 0–9 as polylines in a unit glyph box.

Coordinates: x to the right, y up, glyph box height 1 (baseline y = 0, cap height y = 1), width
`GLYPH_WIDTH[c]` (≤ 1). Each glyph is a list of strokes; a stroke is an (S, 2) float array drawn with
the pen down, in order. Curves are polylines through arc samples (`_arc`), fine enough (≤ 10° per
segment) for a pen path resampled at the control rate.
"""

from __future__ import annotations

import math

import numpy as np

from dextag.errors import DextagError

Stroke = np.ndarray  # (S, 2), unit glyph box


def _arc(cx: float, cy: float, rx: float, ry: float, start_deg: float, end_deg: float, step_deg: float = 10.0):
    """Points on an ellipse arc from start to end (degrees, counter-clockwise positive), both ends included."""
    n = max(2, int(math.ceil(abs(end_deg - start_deg) / step_deg)) + 1)
    a = np.radians(np.linspace(start_deg, end_deg, n))
    return [(cx + rx * math.cos(t), cy + ry * math.sin(t)) for t in a]


def _s(*parts) -> Stroke:
    """Join points and point lists into one stroke, dropping consecutive duplicates."""
    pts: list[tuple[float, float]] = []
    for p in parts:
        seq = p if isinstance(p, list) else [p]
        for q in seq:
            if not pts or np.hypot(q[0] - pts[-1][0], q[1] - pts[-1][1]) > 1e-9:
                pts.append((float(q[0]), float(q[1])))
    return np.asarray(pts, dtype=np.float64)


# Each entry: (width, strokes). Widths are in glyph-box heights.
_GLYPHS: dict[str, tuple[float, list[Stroke]]] = {
    "A": (0.7, [_s((0, 0), (0.35, 1), (0.7, 0)), _s((0.12, 0.35), (0.58, 0.35))]),
    "B": (0.6, [_s((0, 0), (0, 1), (0.4, 1), _arc(0.4, 0.75, 0.17, 0.25, 90, -90), (0, 0.5)),
                _s((0, 0.5), (0.4, 0.5), _arc(0.4, 0.25, 0.2, 0.25, 90, -90), (0, 0))]),
    "C": (0.7, [_s(_arc(0.4, 0.5, 0.4, 0.5, 45, 315))]),
    "D": (0.6, [_s((0, 0), (0, 1), (0.2, 1), _arc(0.2, 0.5, 0.4, 0.5, 90, -90), (0, 0))]),
    "E": (0.55, [_s((0.55, 1), (0, 1), (0, 0), (0.55, 0)), _s((0, 0.5), (0.45, 0.5))]),
    "F": (0.55, [_s((0.55, 1), (0, 1), (0, 0)), _s((0, 0.5), (0.45, 0.5))]),
    "G": (0.8, [_s(_arc(0.4, 0.5, 0.4, 0.5, 45, 360), (0.8, 0.45), (0.45, 0.45))]),
    "H": (0.6, [_s((0, 0), (0, 1)), _s((0.6, 0), (0.6, 1)), _s((0, 0.5), (0.6, 0.5))]),
    "I": (0.3, [_s((0.15, 0), (0.15, 1)), _s((0, 1), (0.3, 1)), _s((0, 0), (0.3, 0))]),
    "J": (0.5, [_s((0.5, 1), (0.5, 0.25), _arc(0.25, 0.25, 0.25, 0.25, 0, -180))]),
    "K": (0.6, [_s((0, 0), (0, 1)), _s((0.6, 1), (0, 0.4)), _s((0.2, 0.58), (0.6, 0))]),
    "L": (0.5, [_s((0, 1), (0, 0), (0.5, 0))]),
    "M": (0.8, [_s((0, 0), (0, 1), (0.4, 0.35), (0.8, 1), (0.8, 0))]),
    "N": (0.6, [_s((0, 0), (0, 1), (0.6, 0), (0.6, 1))]),
    "O": (0.8, [_s(_arc(0.4, 0.5, 0.4, 0.5, 90, 450))]),
    "P": (0.6, [_s((0, 0), (0, 1), (0.35, 1), _arc(0.35, 0.75, 0.25, 0.25, 90, -90), (0, 0.5))]),
    "Q": (0.8, [_s(_arc(0.4, 0.5, 0.4, 0.5, 90, 450)), _s((0.5, 0.25), (0.8, 0))]),
    "R": (0.6, [_s((0, 0), (0, 1), (0.35, 1), _arc(0.35, 0.75, 0.25, 0.25, 90, -90), (0, 0.5)),
                _s((0.25, 0.5), (0.6, 0))]),
    "S": (0.6, [_s(_arc(0.3, 0.75, 0.28, 0.25, 20, 270), _arc(0.3, 0.25, 0.3, 0.25, 90, -160))]),
    "T": (0.6, [_s((0, 1), (0.6, 1)), _s((0.3, 1), (0.3, 0))]),
    "U": (0.6, [_s((0, 1), (0, 0.3), _arc(0.3, 0.3, 0.3, 0.3, 180, 360), (0.6, 1))]),
    "V": (0.7, [_s((0, 1), (0.35, 0), (0.7, 1))]),
    "W": (0.9, [_s((0, 1), (0.2, 0), (0.45, 0.7), (0.7, 0), (0.9, 1))]),
    "X": (0.6, [_s((0, 1), (0.6, 0)), _s((0, 0), (0.6, 1))]),
    "Y": (0.6, [_s((0, 1), (0.3, 0.5), (0.6, 1)), _s((0.3, 0.5), (0.3, 0))]),
    "Z": (0.6, [_s((0, 1), (0.6, 1), (0, 0), (0.6, 0))]),
    "0": (0.6, [_s(_arc(0.3, 0.5, 0.3, 0.5, 90, 450)), _s((0.1, 0.15), (0.5, 0.85))]),
    "1": (0.4, [_s((0.05, 0.8), (0.25, 1), (0.25, 0)), _s((0.05, 0), (0.4, 0))]),
    "2": (0.6, [_s(_arc(0.3, 0.7, 0.3, 0.3, 160, -30), (0, 0), (0.6, 0))]),
    "3": (0.6, [_s(_arc(0.3, 0.75, 0.27, 0.25, 150, -90), _arc(0.3, 0.25, 0.3, 0.25, 90, -150))]),
    "4": (0.6, [_s((0.45, 0), (0.45, 1), (0, 0.3), (0.6, 0.3))]),
    "5": (0.6, [_s((0.55, 1), (0.05, 1), (0.02, 0.55), _arc(0.3, 0.3, 0.3, 0.3, 120, -150))]),
    "6": (0.6, [_s(_arc(0.3, 0.7, 0.3, 0.3, 60, 180), (0, 0.3), _arc(0.3, 0.3, 0.3, 0.3, 180, 540))]),
    "7": (0.6, [_s((0, 1), (0.6, 1), (0.2, 0))]),
    "8": (0.6, [_s(_arc(0.3, 0.75, 0.25, 0.25, -90, 270)),
                _s(_arc(0.3, 0.25, 0.3, 0.25, 90, 450))]),
    "9": (0.6, [_s(_arc(0.3, 0.7, 0.3, 0.3, 0, 360), (0.6, 0.3), _arc(0.3, 0.3, 0.3, 0.3, 0, -120))]),
}

GLYPHS = tuple(_GLYPHS)
SPACE_WIDTH = 0.5
LETTER_GAP = 0.25


def glyph(char: str) -> tuple[float, list[Stroke]]:
    """(width, strokes) of one character (case-insensitive). Raises `DextagError` for unknown characters."""
    c = char.upper()
    if c not in _GLYPHS:
        raise DextagError(f"traj:text: expected characters A-Z, 0-9 or space, found {char!r}")
    width, strokes = _GLYPHS[c]
    return width, [s.copy() for s in strokes]


def layout_text(text: str) -> tuple[list[Stroke], float]:
    """Lay a line of text out left to right. Returns (strokes in text units (height 1), total width)."""
    if not text.strip():
        raise DextagError("traj:text: expected at least one character A-Z or 0-9, found an empty text")
    strokes: list[Stroke] = []
    x = 0.0
    for i, c in enumerate(text):
        if c == " ":
            x += SPACE_WIDTH
            continue
        width, glyph_strokes = glyph(c)
        strokes += [s + np.array([x, 0.0]) for s in glyph_strokes]
        x += width + (LETTER_GAP if i < len(text) - 1 else 0.0)
    return strokes, x
