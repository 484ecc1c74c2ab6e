"""A small raster plotting canvas on NumPy and Pillow: the run's PNGs without Matplotlib.

:class:`Figure` is a canvas of a given size and dpi holding :class:`Axes` at fixed
margins (:meth:`Figure.subplots`, as Matplotlib's ``subplots_adjust``); an axes holds
polylines (solid or dashed), full-height bands, a polyline coloured by a value
(:meth:`Axes.colored_line`, the phase portrait's colour by τ), star markers, an image map
(:meth:`Axes.image`, a ``pcolormesh`` of cell centres) and a legend, with "nice" ticks
(:func:`nice_ticks`, 1-2-5 steps), a grid, labels, a title and an optional secondary top
axis (:meth:`Axes.secondary_top`). :meth:`Figure.colorbar` adds a colour bar; the
colours are :mod:`fe_frog.output.colors`'.

An axes' data (curves, bands, markers, its legend) are drawn at ``scale`` times the final
size and reduced with a box filter (:meth:`Axes._layer`): the anti-aliasing of lines and
edges; frames and ticks are drawn on whole pixels of the final image. Text is FreeType's,
in Matplotlib's DejaVu Sans (found on disk, Matplotlib is not imported), so θ, ż, τ, ε,
± render. Layout is lazy: an axes' limits, ticks and legend are worked out when the
figure is rendered, from everything drawn in it. No Matplotlib, no DOLFINx.
"""

from __future__ import annotations

import importlib.util
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from fe_frog.output.colors import Mappable, colormap, to_rgb

__all__ = ["Axes", "Figure", "Mappable", "colormap", "font", "nice_ticks", "tick_labels",
           "to_rgb"]  # fmt: skip


#: DejaVu Sans where a system keeps it, if Matplotlib's copy is not there
_SYSTEM_FONTS = ("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                 "/usr/share/fonts/TTF/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf")


@lru_cache(maxsize=1)
def _font_path() -> str | None:
    """Matplotlib's DejaVu Sans, located without importing Matplotlib, else a system one."""
    try:
        spec = importlib.util.find_spec("matplotlib")
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.submodule_search_locations:
        path = Path(spec.submodule_search_locations[0]) / "mpl-data/fonts/ttf/DejaVuSans.ttf"
        if path.is_file():
            return str(path)
    return next((p for p in _SYSTEM_FONTS if Path(p).is_file()), None)


@lru_cache(maxsize=32)
def font(px: int):
    """DejaVu Sans at ``px`` pixels (Pillow's own font, without θ, if there is none)."""
    path = _font_path()
    if path is None:
        return ImageFont.load_default(px)
    return ImageFont.truetype(path, px, layout_engine=ImageFont.Layout.BASIC)


def nice_ticks(lo: float, hi: float, max_intervals: int = 8) -> np.ndarray:
    """Ticks in [lo, hi] at a 1-2-5 step.

    The multiples of the smallest step 1, 2 or 5 x 10^k that gives at most
    ``max_intervals`` intervals between the first and the last tick.
    """
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return np.array([lo]) if math.isfinite(lo) else np.array([])
    span = hi - lo
    n = max(1, int(max_intervals))
    k = math.floor(math.log10(span / n))
    for exp in (k - 1, k, k + 1, k + 2):
        for m in (1, 2, 5):
            step = m * 10.0**exp
            tol = 1e-9 * max(1.0, abs(lo / step), abs(hi / step))  # ends on a tick count
            first, last = math.ceil(lo / step - tol), math.floor(hi / step + tol)
            if last - first <= n:
                ticks = np.arange(first, last + 1) * step
                return np.where(np.abs(ticks) < step * 1e-9, 0.0, ticks)
    return np.array([lo, hi])  # not reached: the step 10^(k+2) fits every span


def tick_labels(ticks) -> list[str]:
    """Labels with as many decimals as the step needs, a true minus sign, no '-0'."""
    ticks = np.asarray(ticks, float)
    if ticks.size == 0:
        return []
    step = float(np.min(np.diff(ticks))) if ticks.size > 1 else abs(ticks[0]) or 1.0
    big = float(np.max(np.abs(ticks)))
    if big >= 1e6 or step < 1e-5:
        out = [f"{t:.3g}" for t in ticks]
    else:
        dec = max(0, -math.floor(math.log10(step) + 1e-9))
        out = [f"{t:.{dec}f}" for t in ticks]
    out = [s[1:] if s.startswith("-") and float(s) == 0.0 else s for s in out]  # no -0.0
    return [s.replace("-", "\u2212") for s in out]


def _limits(lo, hi, margin):
    if hi - lo <= 1e-12 * max(1.0, abs(lo)):  # a constant: a unit (or 5 %) either side
        d = 0.05 * abs(lo) if lo != 0 else 1.0
        return lo - d, hi + d
    d = margin * (hi - lo)
    return lo - d, hi + d


def _range(arrays) -> tuple[float, float]:
    a = np.concatenate(arrays) if arrays else np.array([])
    a = a[np.isfinite(a)]
    return (float(a.min()), float(a.max())) if a.size else (0.0, 1.0)


def _dashed(xy: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """The 'on' pieces of the polyline ``xy`` (pixels) for a dash pattern ``on``, ``off``."""
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
    period = on + off
    cuts = np.arange(0.0, s[-1], period)
    b = np.unique(np.r_[s, cuts, cuts + on])
    b = b[b <= s[-1]]
    pts = np.stack([np.interp(b, s, xy[:, 0]), np.interp(b, s, xy[:, 1])], 1)
    lit = np.fmod(0.5 * (b[:-1] + b[1:]), period) < on  # each interval between them
    return [pts[i:j + 1] for i, j in _runs(lit)]


def _polyline(draw, xy: np.ndarray, color, width: int) -> None:
    """A wide polyline with round joints where it turns by more than 20 degrees.

    Pillow's own ``joint="curve"`` draws a pie slice at every vertex, from Python (0.1 s
    for the time histories): here a disc only where a gap would show.
    """
    draw.line(xy.ravel().tolist(), fill=color, width=width)
    if width <= 2 or len(xy) < 3:
        return
    d = np.diff(xy, axis=0)
    a, b = d[:-1], d[1:]
    cos = (a * b).sum(1) / np.maximum(np.hypot(*a.T) * np.hypot(*b.T), 1e-12)
    r = 0.5 * (width - 1)
    for cx, cy in xy[1:-1][cos < 0.94]:
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=color)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The [start, end) index ranges where ``mask`` is True."""
    d = np.diff(np.r_[0, np.asarray(mask, np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


class Axes:
    """One plotting area: its items are drawn, and its layout worked out, at render time."""

    def __init__(self, fig: Figure, box: tuple[float, float, float, float]) -> None:
        self.fig, self.box = fig, list(box)  # canvas pixels: x0, y0 (top), x1, y1 (bottom)
        self.items: list[tuple] = []
        self.xlim = self.ylim = None
        self.xlabel = self.ylabel = self.title = ""
        self.grid_on, self.legend_opts, self.top = False, None, None
        self.xticklabels = True
        self.sticky = [False, False]  # limits at the data's edges (images), no margin
        self.cbar: Mappable | None = None  # a colour bar's axes: ticks on the right
        self.ticks: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    # --- what is drawn
    def plot(self, x, y, color="C0", lw=1.5, ls="-", label=None) -> None:
        """A polyline (points where x or y is not finite break it); ``ls`` '-' or '--'."""
        self.items.append(("line", np.asarray(x, float), np.asarray(y, float),
                           to_rgb(color), lw, ls, label))  # fmt: skip

    def bands(self, x0, x1, color="0.9") -> None:
        """Full-height shaded spans [x0[i], x1[i]] (x in data, y the whole axes)."""
        self.items.append(("bands", np.asarray(x0, float), np.asarray(x1, float),
                           to_rgb(color)))  # fmt: skip

    def colored_line(self, x, y, c, cmap="viridis", lw=1.5, vmin=None, vmax=None) -> Mappable:
        """A polyline whose segments take the colour of ``c`` (one value a point)."""
        c = np.asarray(c, float)
        m = Mappable(cmap, float(np.nanmin(c) if vmin is None else vmin),
                     float(np.nanmax(c) if vmax is None else vmax))  # fmt: skip
        self.items.append(("cline", np.asarray(x, float), np.asarray(y, float), c, m, lw))
        return m

    def marker(self, x, y, color="r", size=12, label=None) -> None:
        """A five-pointed star of ``size`` points at each (x, y)."""
        self.items.append(("star", np.atleast_1d(np.asarray(x, float)),
                           np.atleast_1d(np.asarray(y, float)), to_rgb(color), size, label))

    def image(self, xc, yc, values, cmap="viridis", vmin=None, vmax=None) -> Mappable:
        """A map of cells centred on ``xc`` x ``yc`` (``values[j, i]`` at (xc[i], yc[j]))."""
        v = np.asarray(values, float)
        m = Mappable(cmap, float(np.nanmin(v) if vmin is None else vmin),
                     float(np.nanmax(v) if vmax is None else vmax))  # fmt: skip
        ex, ey = (self._edges(np.asarray(c, float)) for c in (xc, yc))
        self.items.append(("image", ex, ey, v, m))
        self.sticky = [True, True]
        return m

    @staticmethod
    def _edges(c: np.ndarray) -> np.ndarray:
        if c.size == 1:
            return np.array([c[0] - 0.5, c[0] + 0.5])
        mid = 0.5 * (c[1:] + c[:-1])
        return np.r_[2 * c[0] - mid[0], mid, 2 * c[-1] - mid[-1]]

    # --- decoration
    def set_xlim(self, lo, hi) -> None:
        """Fix the x range (else the data's, plus 5 %)."""
        self.xlim = (float(lo), float(hi))

    def set_ylim(self, lo, hi) -> None:
        """Fix the y range (else the data's, plus 5 %)."""
        self.ylim = (float(lo), float(hi))

    def set_xlabel(self, text: str) -> None:
        """The label under the x tick labels."""
        self.xlabel = text

    def set_ylabel(self, text: str) -> None:
        """The label left of the y tick labels (right of a colour bar's), rotated."""
        self.ylabel = text

    def set_title(self, text: str) -> None:
        """The title over the axes (over a secondary top axis too)."""
        self.title = text

    def grid(self, on: bool = True) -> None:
        """Light grey lines at the ticks, under the curves."""
        self.grid_on = on

    def legend(self, loc: str = "best", size: float = 8) -> None:
        """A legend of the labelled lines and markers at ``loc`` ('best', 'upper right', ...)."""
        self.legend_opts = (loc, size)

    def secondary_top(self, factor: float, label: str, size: float = 7) -> None:
        """A top axis in units ``factor`` times the bottom one's (t [s] over τ)."""
        self.top = (float(factor), label, size)

    # --- layout
    def data_limits(self) -> tuple[tuple, tuple]:
        """The (x, y) data ranges of the items (bands count in x only)."""
        xs, ys = [], []
        for it in self.items:
            if it[0] == "bands":
                xs += [it[1], it[2]]
            else:  # a line, coloured line, marker or image (its cell edges)
                xs.append(it[1])
                ys.append(it[2])
        return _range(xs), _range(ys)

    def autoscale(self, xdata=None) -> None:
        """Limits (unless set) at the data range plus 5 % (none for an image's edges)."""
        dx, dy = self.data_limits()
        dx = xdata or dx
        if self.xlim is None:
            self.xlim = _limits(*dx, 0.0 if self.sticky[0] else 0.05)
        if self.ylim is None:
            self.ylim = _limits(*dy, 0.0 if self.sticky[1] else 0.05)

    def to_px(self, x, y, origin=True) -> np.ndarray:
        """Pixel coordinates (N x 2) of data points in the final image.

        ``origin=False``: from the axes' top left corner.
        """
        x0, y0, x1, y1 = self.box
        (a, b), (c, d) = self.xlim, self.ylim
        px = (np.asarray(x, float) - a) / (b - a) * (x1 - x0)
        py = (d - np.asarray(y, float)) / (d - c) * (y1 - y0)
        if origin:
            px, py = px + x0, py + y0
        return np.stack([np.ravel(px), np.ravel(py)], 1)

    def _ticks(self) -> None:
        x0, y0, x1, y1 = self.box
        size = self.fig.pt * 10  # the tick labels' size, as Matplotlib's tick space
        nx = min(9, (x1 - x0) / (3 * size))
        t = nice_ticks(*self.xlim, nx)
        self.ticks["x"] = (t, self.to_px(t, np.full(t.size, self.ylim[0]))[:, 0])
        t = nice_ticks(*self.ylim, min(9, max(2, (y1 - y0) / (2 * size))))
        self.ticks["y"] = (t, self.to_px(np.full(t.size, self.xlim[0]), t)[:, 1])
        if self.top:
            f = self.top[0]
            t = nice_ticks(self.xlim[0] * f, self.xlim[1] * f, nx)
            self.ticks["top"] = (t, self.to_px(t / f, np.zeros(t.size))[:, 0])

    def _layer(self) -> Image.Image:
        """The data layer, at the axes' box's size.

        The items (and the legend) are drawn at ``scale`` times that size, clipped to the
        box, and reduced with a box filter: their anti-aliasing.
        """
        k = self.fig.scale
        if all(it[0] == "image" for it in self.items) and not self.legend_opts:
            k = 1  # cells on whole pixels: nothing to smooth (3x faster for θ(x, τ))
        x0, y0, x1, y1 = self.box
        w, h = (x1 - x0) * k, (y1 - y0) * k
        layer = Image.new("RGB", (w, h), "white")
        draw = ImageDraw.Draw(layer)
        pt = self.fig.pt * k  # layer pixels per point

        def px(x, y):
            return self.to_px(x, y, origin=False) * k

        for it in self.items:  # bands and images under the grid
            if it[0] == "bands":
                for a, b in zip(px(it[1], 0 * it[1])[:, 0], px(it[2], 0 * it[2])[:, 0],
                                strict=True):  # fmt: skip
                    if round(b) > round(a):  # the columns whose left edge is in [a, b)
                        draw.rectangle([round(a), 0, round(b) - 1, h], fill=it[3])
            elif it[0] == "image":
                layer.paste(self._image_layer(it, w, h))
        if self.grid_on:
            g, gw = (222, 222, 222), max(1, round(0.8 * pt))
            for p in (self.ticks["x"][1] - x0) * k:
                draw.line([(p, 0), (p, h)], fill=g, width=gw)
            for p in (self.ticks["y"][1] - y0) * k:
                draw.line([(0, p), (w, p)], fill=g, width=gw)
        lim = 4.0 * max(w, h)

        def clipped(x, y):  # far points kept inside Pillow's coordinates, ±inf as NaN
            xy = px(x, y)
            xy[~np.isfinite(xy)] = np.nan
            return np.clip(xy, -lim, lim)

        for it in self.items:
            if it[0] == "line":
                xy = clipped(it[1], it[2])
                width = max(1, int(it[4] * pt + 0.5))
                for a, b in _runs(np.isfinite(xy).all(1)):
                    for piece in _pieces(xy[a:b], it[5], it[4] * pt):
                        _polyline(draw, piece, it[3], width)
            elif it[0] == "cline":
                self._draw_cline(draw, it, clipped(it[1], it[2]), pt)
            elif it[0] == "star":
                for cx, cy in px(it[1], it[2]):
                    draw.polygon(_star(cx, cy, 0.5 * it[4] * pt), fill=it[3])
        if self.legend_opts:
            self._legend(draw, w, h, pt)
        return layer.reduce(k) if k > 1 else layer

    @staticmethod
    def _draw_cline(draw, it, xy, pt) -> None:
        m, width = it[4], max(1, int(it[5] * pt + 0.5))
        c = 0.5 * (it[3][1:] + it[3][:-1])  # a segment's value: its ends' mean
        span = m.vmax - m.vmin or 1.0
        level = np.clip(np.nan_to_num((c - m.vmin) / span * 63).round(), 0, 63).astype(int)
        ok = np.isfinite(xy).all(1) & np.isfinite(it[3])
        level[~(ok[1:] & ok[:-1])] = -1  # a segment with an end not finite: not drawn
        lut = colormap(m.cmap)[np.linspace(0, 255, 64).round().astype(int)]  # 64 colours
        cuts = np.flatnonzero(np.diff(level)) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, level.size], strict=True):
            if level[a] >= 0:
                _polyline(draw, xy[a:b + 1], tuple(int(v) for v in lut[level[a]]), width)

    def _image_layer(self, it, w, h) -> Image.Image:
        _, ex, ey, v, m = it
        (a, b), (c, d) = self.xlim, self.ylim
        xs = a + (np.arange(w) + 0.5) / w * (b - a)  # pixel centres in data
        ys = d - (np.arange(h) + 0.5) / h * (d - c)
        ix = np.searchsorted(ex, xs) - 1
        iy = np.searchsorted(ey, ys) - 1
        inside_x = (ix >= 0) & (ix < v.shape[1])
        inside_y = (iy >= 0) & (iy < v.shape[0])
        rgb = m.colors(v)[np.clip(iy, 0, v.shape[0] - 1)][:, np.clip(ix, 0, v.shape[1] - 1)]
        rgb[~inside_y] = 255
        rgb[:, ~inside_x] = 255
        return Image.fromarray(np.ascontiguousarray(rgb))

    def _render(self, canvas: Image.Image, draw: ImageDraw.ImageDraw) -> None:
        """The data layer, the frame, ticks and tick labels, labels and title (final pixels)."""
        fig, pt = self.fig, self.fig.pt
        x0, y0, x1, y1 = self.box
        canvas.paste(self._layer(), (x0, y0))
        ink = (0, 0, 0)
        tick = round(3.5 * pt)
        draw.rectangle([x0 - 1, y0 - 1, x1, y1], outline=ink, width=1)
        gap = round(3.5 * pt) + tick
        tx, px = self.ticks["x"] if self.cbar is None else ([], [])
        for p in px:
            draw.line([(p, y1), (p, y1 + tick)], fill=ink, width=1)
        below = y1
        if self.xticklabels and self.cbar is None:
            for s, p in zip(tick_labels(tx), px, strict=True):
                fig.text(p, y1 + gap, s, 10, "mt")
            below = y1 + gap + 10 * pt
        if self.xlabel:
            fig.text(0.5 * (x0 + x1), below + 3.5 * pt, self.xlabel, 10, "mt")
        ty, py = self.ticks["y"]
        side, sign, anchor = (x1, 1, "lm") if self.cbar else (x0 - 1, -1, "rm")
        labels = tick_labels(ty)
        for s, p in zip(labels, py, strict=True):
            draw.line([(side, p), (side + sign * tick, p)], fill=ink, width=1)
            fig.text(side + sign * gap, p, s, 10, anchor)
        widest = max((font(round(10 * pt)).getlength(s) for s in labels), default=0.0)
        if self.ylabel:
            fig.text(side + sign * (gap + widest + 4 * pt), 0.5 * (y0 + y1), self.ylabel, 10,
                     "rm" if sign < 0 else "lm", rotate=True)  # fmt: skip
        above = y0
        if self.top:
            _, label, size = self.top
            tt, tp = self.ticks["top"]
            for s, p in zip(tick_labels(tt), tp, strict=True):
                draw.line([(p, y0 - 1), (p, y0 - 1 - tick)], fill=ink, width=1)
                fig.text(p, y0 - tick - 2 * pt, s, size, "mb")
            above = y0 - tick - (3 + size) * pt
            fig.text(0.5 * (x0 + x1), above, label, size + 1, "mb")
            above -= (size + 3) * pt
        if self.title:
            fig.text(0.5 * (x0 + x1), above - 5 * pt, self.title, 12, "mb")

    def _legend(self, draw, w, h, pt) -> None:
        """The legend, drawn into the data layer (``w`` x ``h``, ``pt`` pixels a point)."""
        entries = [it for it in self.items if it[0] in ("line", "star") and it[-1]]
        if not entries:
            return
        loc, size = self.legend_opts
        f = font(round(size * pt))
        fs = size * pt
        row, handle, pad = 1.45 * fs, 2.0 * fs, 0.5 * fs
        bw = pad * 3 + handle + max(f.getlength(e[-1]) for e in entries)
        bh = pad * 2 + row * len(entries)
        m = 0.6 * fs
        spots = {"upper right": (w - m - bw, m), "upper left": (m, m),
                 "lower left": (m, h - m - bh), "lower right": (w - m - bw, h - m - bh),
                 "upper center": (0.5 * (w - bw), m), "lower center": (0.5 * (w - bw), h - m - bh)}
        if loc == "best":  # the spot over the fewest points of the lines (Matplotlib's order)
            k = w / (self.box[2] - self.box[0])
            pts = np.concatenate([self.to_px(it[1], it[2], origin=False) * k for it in self.items
                                  if it[0] in ("line", "cline", "star")])  # fmt: skip

            def cover(xy):
                return int(np.count_nonzero((pts[:, 0] >= xy[0]) & (pts[:, 0] <= xy[0] + bw)
                                            & (pts[:, 1] >= xy[1]) & (pts[:, 1] <= xy[1] + bh)))

            loc = min(spots, key=lambda key: cover(spots[key]))
        lx, ly = spots[loc]
        draw.rounded_rectangle([lx, ly, lx + bw, ly + bh], radius=0.3 * fs, fill=(255, 255, 255),
                               outline=(204, 204, 204), width=max(1, round(0.8 * pt)))
        for i, e in enumerate(entries):
            cy = ly + pad + row * (i + 0.5)
            hx = lx + pad
            if e[0] == "star":
                draw.polygon(_star(hx + 0.5 * handle, cy, 0.5 * e[4] * pt), fill=e[3])
            else:
                for piece in _pieces(np.array([[hx, cy], [hx + handle, cy]]), e[5], e[4] * pt):
                    draw.line(piece.ravel().tolist(), fill=e[3], width=max(1, round(e[4] * pt)))
            draw.text((hx + handle + pad, cy), e[-1], font=f, fill=(0, 0, 0), anchor="lm")


def _pieces(xy: np.ndarray, ls: str, lw_px: float) -> list[np.ndarray]:
    """The pieces of a polyline of width ``lw_px`` pixels drawn with line style ``ls``.

    '-' or '--' (Matplotlib's dash: 3.7 line widths on, 1.6 off).
    """
    return [xy] if ls == "-" else _dashed(xy, 3.7 * lw_px, 1.6 * lw_px)


def _star(cx, cy, r) -> list[tuple[float, float]]:
    ang = np.pi / 2 + np.arange(10) * np.pi / 5
    rad = np.where(np.arange(10) % 2 == 0, r, 0.4 * r)
    return list(zip(cx + rad * np.cos(ang), cy - rad * np.sin(ang), strict=True))


class Figure:
    """A canvas of ``figsize`` inches at ``dpi``.

    The axes' data are drawn at ``scale`` times the final size (:meth:`Axes._layer`);
    text, frames and ticks at the final size (text anti-aliased by FreeType). 2, not 3:
    the time histories took 49 against 95 ms (on the critical path of a run), and their
    curves look the same at 110 dpi.
    """

    def __init__(self, figsize=(6.4, 4.8), dpi: float = 110, scale: int = 2) -> None:
        self.W, self.H = round(figsize[0] * dpi), round(figsize[1] * dpi)
        self.scale = max(1, int(scale))
        self.pt = dpi / 72.0  # pixels per point
        self.axes: list[Axes] = []
        self.shared: list[list[Axes]] = []
        self._texts: list[tuple] = []
        self._sup = None

    def add_axes(self, rect) -> Axes:
        """An axes at ``rect`` = (left, bottom, width, height) in figure fractions."""
        left, bottom, width, height = rect
        ax = Axes(self, (round(left * self.W), round((1 - bottom - height) * self.H),
                         round((left + width) * self.W), round((1 - bottom) * self.H)))
        self.axes.append(ax)
        return ax

    def subplots(self, nrows=1, ncols=1, *, left=0.125, right=0.9, bottom=0.11, top=0.88,
                 hspace=0.2, wspace=0.2, sharex=False) -> list[Axes]:  # fmt: skip
        """A grid of axes (row by row) with Matplotlib's ``subplots_adjust`` margins.

        ``sharex``: one x range, tick labels on the bottom row only.
        """
        w = (right - left) / (ncols + wspace * (ncols - 1))
        h = (top - bottom) / (nrows + hspace * (nrows - 1))
        out = []
        for r in range(nrows):
            for c in range(ncols):
                out.append(self.add_axes((left + c * w * (1 + wspace),
                                          top - h - r * h * (1 + hspace), w, h)))  # fmt: skip
        if sharex:
            self.shared.append(out)
            for ax in out[: (nrows - 1) * ncols]:
                ax.xticklabels = False
        return out

    def colorbar(self, m: Mappable, ax: Axes, label: str = "") -> Axes:
        """A colour bar right of ``ax``, which gives up 20 % of its width (as Matplotlib's)."""
        x0, y0, x1, y1 = ax.box
        w = x1 - x0
        ax.box[2] = round(x0 + 0.80 * w)
        cx = round(x0 + 0.85 * w)
        cb = Axes(self, (cx, y0, cx + max(4, round((y1 - y0) / 20.0)), y1))
        v = np.linspace(m.vmin, m.vmax, 256)
        cb.image([0.5], v, v[:, None], cmap=m.cmap, vmin=m.vmin, vmax=m.vmax)
        cb.cbar, cb.ylabel = m, label
        cb.set_xlim(0.0, 1.0)
        if m.vmax > m.vmin:
            cb.set_ylim(m.vmin, m.vmax)
        self.axes.append(cb)
        return cb

    def suptitle(self, text: str, size: float = 10) -> None:
        """The figure's title, centred at the top."""
        self._sup = (text, size)

    def text(self, x, y, s, size, anchor="la", rotate=False, color=(0, 0, 0)) -> None:
        """Text at pixel (x, y), ``size`` in points, at Pillow's two-letter ``anchor``.

        ``rotate``: read bottom to top (a y label), anchored as the rotated box.
        """
        self._texts.append((x, y, s, size, anchor, rotate, color))

    def _draw_text(self, canvas, draw, x, y, s, size, anchor, rotate, color) -> None:
        f = font(max(1, round(size * self.pt)))
        if not rotate:
            draw.text((x, y), s, font=f, fill=color, anchor=anchor)
            return
        _, _, r, b = f.getbbox(s, anchor="lt")
        mask = Image.new("L", (int(r) + 2, int(b) + 2), 0)
        ImageDraw.Draw(mask).text((0, 0), s, font=f, fill=255, anchor="lt")
        mask = mask.rotate(90, expand=True)
        w, h = mask.size
        ox = {"l": x, "r": x - w}.get(anchor[0], x - w / 2)
        canvas.paste(color, (round(ox), round(y - h / 2)), mask)

    def render(self) -> Image.Image:
        """The figure as an RGB image."""
        for group in self.shared:
            lo = min(a.data_limits()[0][0] for a in group)
            hi = max(a.data_limits()[0][1] for a in group)
            for a in group:
                a.autoscale((lo, hi))
        canvas = Image.new("RGB", (self.W, self.H), "white")
        draw = ImageDraw.Draw(canvas)
        for ax in self.axes:
            ax.autoscale()
            ax._ticks()
            ax._render(canvas, draw)
        if self._sup:
            self.text(self.W / 2, 0.018 * self.H, self._sup[0], self._sup[1], "mt")
        for t in self._texts:
            self._draw_text(canvas, draw, *t)
        return canvas

    def save(self, path) -> Path:
        """The PNG (zlib level 1: fast, a little larger)."""
        self.render().save(path, format="PNG", compress_level=1)
        return Path(path)
