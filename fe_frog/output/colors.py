"""Colours of the Pillow figures: Matplotlib's colour names, viridis and inferno.

:func:`to_rgb` reads the colours :mod:`fe_frog.output.plotting_pil` names ('C0'..'C9',
'k', '#rrggbb', a grey '0.9'); :func:`colormap` is a 256-entry lookup table;
:class:`Mappable` maps values to colours for a colour bar. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Mappable", "colormap", "to_rgb"]

#: 17 evenly spaced samples of Matplotlib's viridis and inferno (its ``_cm_listed``
#: tables), interpolated linearly in RGB by :func:`colormap`
_ANCHORS = {
    "viridis": "440154 48186a 472d7b 424086 3b528b 33638d 2c728e 26828e 21918c 1fa088 "
               "28ae80 3fbc73 5ec962 84d44b addc30 d8e219 fde725",
    "inferno": "000004 0b0724 210c4a 3d0965 57106e 71196e 8a226a a32c61 bc3754 d24644 "
               "e45a31 f1731d f98e09 fcac11 f9cb35 f2ea69 fcffa4",
}  # fmt: skip
#: Matplotlib's default colour cycle C0..C9 and the one-letter colours used here
_NAMED = {f"C{i}": c for i, c in enumerate(
    "#1f77b4 #ff7f0e #2ca02c #d62728 #9467bd #8c564b #e377c2 #7f7f7f #bcbd22 #17becf".split())}
_NAMED.update(k="#000000", r="#ff0000", w="#ffffff", b="#0000ff", g="#008000")


def to_rgb(color) -> tuple[int, int, int]:
    """An RGB triple from '#rrggbb', 'C0'..'C9', 'k'/'r'/'w'/'b'/'g', a grey '0.9' or a triple."""
    if isinstance(color, tuple | list):
        return tuple(int(c) for c in color[:3])
    c = _NAMED.get(color, color)
    if c.startswith("#") and len(c) == 7:
        return tuple(int(c[i:i + 2], 16) for i in (1, 3, 5))
    grey = round(float(c) * 255)  # a grey level in [0, 1], as Matplotlib's '0.9'
    return grey, grey, grey


@lru_cache(maxsize=4)
def colormap(name: str) -> np.ndarray:
    """A 256 x 3 uint8 lookup table of ``name`` ('viridis' or 'inferno')."""
    anchors = np.array([to_rgb("#" + h) for h in _ANCHORS[name].split()], float)
    t = np.linspace(0.0, 1.0, 256)
    knots = np.linspace(0.0, 1.0, len(anchors))
    return np.stack([np.interp(t, knots, anchors[:, i]) for i in range(3)], 1).round().astype(
        np.uint8)


@dataclass
class Mappable:
    """What a colour bar shows: a colormap's name and the value range it spans."""

    cmap: str
    vmin: float
    vmax: float

    def colors(self, values) -> np.ndarray:
        """RGB (uint8) of ``values`` (NaN: white)."""
        span = self.vmax - self.vmin or 1.0
        v = np.asarray(values, float)
        idx = np.clip(((v - self.vmin) / span * 255.0).round(), 0, 255)
        rgb = colormap(self.cmap)[np.nan_to_num(idx, nan=0).astype(int)]
        rgb[~np.isfinite(v)] = 255
        return rgb
