"""Figures in the style of the paper's (PNG, headless).

Signals arrive in SI units; axes show micrometres, milliseconds and kHz.

Speed (``ffc reproduce`` draws 18 figures; docs/design/figures.md): a figure's
cost is matplotlib's objects, not its curves (the report's longest curve has
1,500 points; matplotlib's own path simplification draws a 200,000-sample record
in about 40 ms, while a tick is five artists and about 1 ms to make, a text
about 2 ms to draw). So: fixed margins instead of a tight bounding box (which
draws every figure twice); curves cut to the shown time window; ticks made only
where they are shown (:func:`save_figure`); figures made by :func:`subplots` go
back to a pool when saved, and the next figure of the same layout reuses them
with their tick objects (:func:`release_figures` empties it); PNGs written at
zlib level 3; and :func:`render` draws a list of figures on the available cores
(forked worker processes that inherit the loaded matplotlib and the data;
serial where fork is not available).
"""

from __future__ import annotations

import multiprocessing
import sys
from collections import OrderedDict
from pathlib import Path
from typing import Callable, Iterable, Sequence

import matplotlib

matplotlib.use("Agg")
# titles at the top of their axes, not placed by measuring every tick label above it (7 % of the drawing
# time, measured on the report's figures); nothing of ours draws above an axes' top edge
matplotlib.rcParams["axes.titley"] = 1.0
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import Locator, LogLocator, MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402

from .parallel import can_fork, cores  # noqa: E402

__all__ = ["bode", "bode_coherence", "time_series", "semilogy_series", "Line", "ErrorPanel", "Settle", "ERROR_ZOOM",
           "save_figure", "subplots", "release_figures", "draw", "render", "log_grid"]

_DPI = 100
#: margins [in] of every figure: left (tick labels and the axis label), right, top (the title), bottom
_MARGINS_IN = (0.95, 0.2, 0.45, 0.6)
#: zlib level of the PNGs: 3 writes them in 60 % of level 6's time (PIL's default), 10 % larger (measured on Fig. 12)
_PNG_COMPRESS_LEVEL = 3
#: axis labels [in] from their axes' edge (to the label's near side): y at most this far, and never nearer the
#: figure's edge than a sixth of its height (clear of tick labels as wide as -0.0125 in the default margin);
#: x clear of one line of tick labels, superscripts included
_YLABEL_IN, _XLABEL_IN = 0.8, 0.33
#: rcParams while a figure is drawn: glyphs without FreeType's hinting (a quarter of the text's drawing
#: time, which is a fifth of a figure's; the difference is not visible at 100 dpi)
_DRAW_RC = {"text.hinting": "no_hinting"}


class Line:
    """One curve: x, y and how to draw it."""

    def __init__(self, x, y, label: str = "", style: str = "-", **kw):
        self.x, self.y, self.label, self.style, self.kw = np.asarray(x), np.asarray(y), label, style, kw


#: an error panel shows y - y_d within +- this many epsilon (the band itself is a fifth of its height)
ERROR_ZOOM = 5.0


class Settle:
    """A settling instant to mark on an error panel: time (the panel's x unit), label, colour."""

    def __init__(self, t, label: str, color: str | None = None):
        self.t, self.label, self.color = t, label, color


class ErrorPanel:
    """An error panel zoomed on the settling band, as the paper's Figs. 7, 9, 11 and 13 draw it.

    `lines` are y - y_d in the figure's unit; `epsilon` in the same unit. The panel shows
    +-`zoom` epsilon, the +-epsilon band shaded and edged, and each :class:`Settle` instant as a
    vertical line (a curve that does not settle is said so in the legend, no line).
    """

    def __init__(self, lines: Sequence[Line], *, epsilon: float, settles: Sequence[Settle] = (),
                 zoom: float = ERROR_ZOOM):
        self.lines, self.epsilon, self.settles, self.zoom = list(lines), float(epsilon), list(settles), float(zoom)

    def draw(self, ax, xlim=None) -> None:
        eps = self.epsilon
        ax.axhspan(-eps, eps, color="tab:green", alpha=0.12, lw=0)
        for edge in (-eps, eps):
            ax.axhline(edge, color="tab:green", lw=0.8, ls="--")
        for ln in self.lines:
            ax.plot(*_shown(ln, xlim), ln.style, label=ln.label, **ln.kw)
        for st in self.settles:
            if st.t is None:
                ax.plot([], [], " ", label=f"{st.label}: not settled")
            else:
                ax.axvline(st.t, color=st.color or "0.3", lw=1.0, ls=":", label=st.label)
        ax.set_ylim(-self.zoom * eps, self.zoom * eps)


def save_figure(fig, path: Path, *, tight: bool = False, margins: tuple[float, float, float, float] | None = None) -> Path:
    """Write `fig` as a PNG at `path` (folders created) and close it (a figure from :func:`subplots` goes back
    to the pool instead).

    Fixed margins [in] (left, right, top, bottom; default :data:`_MARGINS_IN`) unless `tight` (a
    bounding box fitted to the content: one more draw, for layouts margins do not suit, such as
    colour bars). With fixed margins, ticks are created only where they are shown (:class:`_ShownTicks`)
    and the axis labels sit at fixed distances from their axes (:func:`_place_labels`). Drawn with
    :data:`_DRAW_RC`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    png = {"pil_kwargs": {"compress_level": _PNG_COMPRESS_LEVEL}}
    with matplotlib.rc_context(_DRAW_RC):
        if tight:
            fig.savefig(path, dpi=_DPI, bbox_inches="tight", **png)
        else:
            w, h = fig.get_size_inches()
            left, right, top, bottom = _MARGINS_IN if margins is None else margins
            fig.subplots_adjust(left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h)
            _shown_ticks(fig)
            _place_labels(fig)
            fig.savefig(path, dpi=_DPI, **png)
    _release(fig)
    return path


def _place_labels(fig) -> None:
    """Every axes' x and y label at a fixed distance from its edge (:data:`_YLABEL_IN`, :data:`_XLABEL_IN`;
    the y label nearer where the figure's margin is narrow), so stacked panels' labels align.

    matplotlib otherwise places each label by measuring the tick labels of every axis sharing it,
    for every axis it draws (a tenth of the report's drawing time, quadratic in stacked panels).
    Labels moved to the right or top are left to matplotlib.
    """
    w, h = fig.get_size_inches()
    for ax in fig.axes:
        box = ax.get_position()
        if ax.yaxis.get_label_position() == "left":
            label_in = ax.yaxis.label.get_size() / 72.0
            off = max(min(_YLABEL_IN, box.x0 * w - 1.15 * label_in), 0.0)
            ax.yaxis.set_label_coords(-off / (box.width * w), 0.5)
        if ax.xaxis.get_label_position() == "bottom":
            ax.xaxis.set_label_coords(0.5, -_XLABEL_IN / (box.height * h))


class _ShownTicks(Locator):
    """A locator that returns what `base` returns inside the axis' view interval only.

    matplotlib makes a tick object (five artists, about 1 ms) for every location its locator returns and
    then draws those inside the view; the default locators return one or two beyond each end (a
    quarter of the report's ticks, half of its minor ones). The kept set is a superset of the drawn one
    (matplotlib's inclusion test is relative 1e-10 in the axis' scale, this one 1e-6), so the figure is
    pixel for pixel the same. Limits are still chosen by `base` (``nonsingular``, ``view_limits``).
    """

    def __init__(self, base: Locator):
        self.base = base

    def set_axis(self, axis) -> None:
        super().set_axis(axis)
        self.base.set_axis(axis)

    def __call__(self):
        locs = np.asarray(self.base())
        if locs.size == 0 or self.axis is None:
            return locs
        scale = self.axis.get_transform()
        lo, hi = sorted(scale.transform(np.asarray(self.axis.get_view_interval(), dtype=float)))
        with np.errstate(all="ignore"):
            t = np.asarray(scale.transform(locs.astype(float)))
        tol = 1e-6 * (hi - lo)
        return locs[(t >= lo - tol) & (t <= hi + tol)]

    def tick_values(self, vmin, vmax):
        return self.base.tick_values(vmin, vmax)

    def nonsingular(self, v0, v1):
        return self.base.nonsingular(v0, v1)

    def view_limits(self, vmin, vmax):
        return self.base.view_limits(vmin, vmax)

    def set_params(self, **kwargs) -> None:
        self.base.set_params(**kwargs)


def _shown_ticks(fig) -> None:
    """Every axis of `fig` gets its major and minor locators wrapped in :class:`_ShownTicks` (once)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if not isinstance(axis.get_major_locator(), _ShownTicks):
                axis.set_major_locator(_ShownTicks(axis.get_major_locator()))
            if not isinstance(axis.get_minor_locator(), _ShownTicks):
                axis.set_minor_locator(_ShownTicks(axis.get_minor_locator()))


#: saved figures of :func:`subplots` waiting for the next figure of their layout (the key), oldest first
_FREE: "OrderedDict[tuple, Figure]" = OrderedDict()
#: layouts kept (each figure holds its pixel buffer, about 3 MB)
_MAX_FREE = 12


def subplots(nrows: int = 1, ncols: int = 1, **kwargs):
    """``(fig, axes)`` as ``plt.subplots(nrows, ncols, **kwargs)`` returns them (``figsize``, ``sharex``,
    ``sharey``, ``squeeze``, ``gridspec_kw``), outside pyplot, drawn with Agg.

    A figure of the same layout saved before by :func:`save_figure` is reused where one is free: its
    axes cleared (``Axes.cla``) but their tick objects kept, which were a third of the figures' drawing
    time. Drawn after any other figure of its layout, a reused figure is byte for byte the figure a new
    one gives (tests/test_plots.py). Figures with figure-level artists (``suptitle``, ``fig.text``,
    figure legends) are not reused.
    """
    key = (nrows, ncols, repr(sorted(kwargs.items())))
    fig = _FREE.pop(key, None)
    if fig is not None:
        _clear(fig)
        return fig, fig._ffc_layout[1]
    opts = dict(kwargs)
    fig = Figure(figsize=opts.pop("figsize", None))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, **opts)
    fig._ffc_layout = (key, axes)
    return fig, axes


def _clear(fig) -> None:
    """`fig`'s axes as new, their tick objects kept (``cla`` would make new ones)."""
    for ax in fig.axes:
        kept = [(axis, axis.majorTicks, axis.minorTicks) for axis in (ax.xaxis, ax.yaxis)]
        ax.cla()
        ax.relim()                          # cla keeps the old data limits: a new figure's start empty
        ax.set_visible(True)
        for axis, major, minor in kept:
            axis.majorTicks, axis.minorTicks = major, minor
            axis.set_clip_path(ax.patch)   # cla made a new background patch; new ticks are clipped to it
        ax.grid(False, which="both")       # cla turns the grid off for the ticks it would make, not for these
    fig.subplots_adjust(wspace=matplotlib.rcParams["figure.subplot.wspace"],
                        hspace=matplotlib.rcParams["figure.subplot.hspace"])


def _release(fig) -> None:
    """A saved figure of :func:`subplots` back to the pool (the one it replaces, and the oldest beyond
    :data:`_MAX_FREE`, dropped); any other closed."""
    layout = getattr(fig, "_ffc_layout", None)
    if layout is None:
        pyplot = sys.modules.get("matplotlib.pyplot")   # not imported here: a third of matplotlib's import
        if pyplot is not None:                          # time, and only pyplot's own figures need closing
            pyplot.close(fig)
        return
    if fig.texts or fig.legends or fig.lines or fig.patches or fig.images or fig.artists:
        return                                       # figure-level artists: not reused (nothing to close)
    _FREE.pop(layout[0], None)
    _FREE[layout[0]] = fig
    while len(_FREE) > _MAX_FREE:
        _FREE.popitem(last=False)


def release_figures() -> None:
    """Empty the pool of :func:`subplots` (the next figures are new ones)."""
    _FREE.clear()


def log_grid(ax, *, x: bool = False, y: bool = False) -> None:
    """Major and minor grid on log axes, the minor ticks at 2 and 5 of each decade only (each tick
    is a costly object: the default 8 per decade made the Bode plots' ticks half their drawing time)."""
    for on, axis in ((x, ax.xaxis), (y, ax.yaxis)):
        if on:
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    ax.grid(True, which="both", alpha=0.3)


def _shown(ln: Line, xlim) -> tuple[np.ndarray, np.ndarray]:
    """The part of a curve inside the x window (one sample beyond each edge, so it runs to the frame)."""
    if xlim is None or ln.x.ndim != 1 or ln.x.size != ln.y.size or ln.x.size < 2:
        return ln.x, ln.y
    inside = np.flatnonzero((ln.x >= xlim[0]) & (ln.x <= xlim[1]))
    if inside.size == 0:
        return ln.x, ln.y
    lo, hi = max(int(inside[0]) - 1, 0), min(int(inside[-1]) + 2, ln.x.size)
    return ln.x[lo:hi], ln.y[lo:hi]


_JOBS: Sequence[Callable[[], Path]] = ()


def _run_job(i: int) -> str:
    return str(_JOBS[i]())


def draw(jobs: Sequence[Callable[[], Path]]) -> list[Path]:
    """Draw figures one after the other in this process; their paths, in the jobs' order."""
    return [Path(job()) for job in jobs]


def render(jobs: Sequence[Callable[[], Path]], *, workers: int | None = None, first: Sequence[int] = ()) -> list[Path]:
    """Draw figures: each job draws one and returns its path; the paths come back in the jobs' order.

    On the available cores (`workers`, default all of them, at most one per job) in forked
    processes, which inherit the data the jobs close over: nothing is pickled but the paths. Where
    fork is not available, or for one worker, in this process. `first`: indices of jobs to start
    before the others (the expensive ones, so that the cores finish together).
    """
    global _JOBS
    n = min(len(jobs), cores() if workers is None else int(workers))
    if n <= 1 or not can_fork():
        return draw(jobs)
    order = [i for i in first if 0 <= i < len(jobs)]
    order += [i for i in range(len(jobs)) if i not in order]
    _JOBS = jobs
    try:
        with multiprocessing.get_context("fork").Pool(n) as pool:
            done = dict(zip(order, pool.map(_run_job, order, chunksize=1)))
    finally:
        _JOBS = ()
    return [Path(done[i]) for i in range(len(jobs))]


def bode(path, f_hz, responses: Sequence[tuple[str, np.ndarray]], *, title: str,
         db: bool = True, unwrap: bool = True, marks_hz: Iterable[float] = ()) -> Path:
    """Magnitude and phase of complex responses against frequency [Hz] (log axis)."""
    fig, (ax1, ax2) = subplots(2, 1, figsize=(7.5, 6), sharex=True)
    f = np.asarray(f_hz)
    for label, h in responses:
        h = np.asarray(h)
        mag = 20 * np.log10(np.maximum(np.abs(h), 1e-300)) if db else np.abs(h)
        ph = np.degrees(np.unwrap(np.angle(h)) if unwrap else np.angle(h))
        ax1.semilogx(f, mag, label=label)
        ax2.semilogx(f, ph, label=label)
    for fm in marks_hz:
        for ax in (ax1, ax2):
            ax.axvline(fm, color="0.8", lw=0.8, zorder=0)
    ax1.set_ylabel("gain [dB]" if db else "gain")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("frequency [Hz]")
    ax1.set_title(title)
    for ax in (ax1, ax2):
        log_grid(ax, x=True)
    ax1.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def bode_coherence(path, f_hz, responses: Sequence[tuple[str, np.ndarray]], coherence, *, title: str,
                   band_hz: tuple[float, float] | None = None, min_coherence: float = 0.9) -> Path:
    """Gain [dB], phase [deg], difference from the measurement [%] and coherence against frequency [Hz].

    The first response is the measurement (thin, solid), the others (models) dashed;
    the third panel shows |G - H| / |H| of each model against the measurement H;
    `band_hz` is shaded (the band the fit is judged in); the coherence panel marks
    `min_coherence`.
    """
    fig, (ax1, ax2, ax4, ax3) = subplots(4, 1, figsize=(7.5, 9.0), sharex=True,
                                             gridspec_kw={"height_ratios": [3, 3, 1.8, 1.3]})
    f = np.asarray(f_hz)
    meas = np.asarray(responses[0][1])
    for i, (label, h) in enumerate(responses):
        h = np.asarray(h)
        style = dict(lw=0.9) if i == 0 else dict(lw=1.2, ls=("--", ":", "-.")[(i - 1) % 3])
        ax1.semilogx(f, 20 * np.log10(np.maximum(np.abs(h), 1e-300)), label=label, **style)
        ax2.semilogx(f, np.degrees(np.unwrap(np.angle(h))), label=label, **style)
        if i > 0:
            rel = np.abs(h - meas) / np.maximum(np.abs(meas), 1e-300)
            ax4.loglog(f, np.maximum(100 * rel, 1e-6), color=f"C{i}", lw=0.9, ls=style["ls"])
    ax4.set_ylabel("|model - H1| / |H1| [%]", fontsize=8)
    ax3.semilogx(f, np.asarray(coherence), color="0.3", lw=0.8)
    ax3.axhline(min_coherence, color="tab:red", ls="--", lw=0.8)
    ax3.set_ylim(-0.05, 1.05)
    if band_hz is not None:
        for ax in (ax1, ax2, ax4, ax3):
            ax.axvspan(max(band_hz[0], f[0]), band_hz[1], color="tab:green", alpha=0.07, lw=0)
    ax1.set_ylabel("gain [dB]")
    ax2.set_ylabel("phase [deg]")
    ax3.set_ylabel("coherence")
    ax3.set_xlabel("frequency [Hz]")
    ax1.set_title(title)
    for ax in (ax1, ax2, ax4, ax3):
        log_grid(ax, x=True, y=ax is ax4)
    ax1.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def time_series(path, panels: Sequence[Sequence[Line] | ErrorPanel], *, title: str, ylabels: Sequence[str],
                xlabel: str = "time [ms]", band: tuple[float, float] | None = None,
                xlim: tuple[float, float] | None = None, marks: Sequence[tuple[float, str]] = (),
                ylim: tuple[float, float] | None = None) -> Path:
    """One or more stacked panels of curves sharing the time axis.

    A panel is a list of :class:`Line` or an :class:`ErrorPanel` (zoomed on the band, settling
    instants marked). `band` = (centre, half-width) draws the settling band on the first panel (its
    edges dashed); `marks` = (x, label) pairs draw labelled vertical lines on every panel (the settling
    instant); `ylim` limits the first panel.
    """
    fig, axes = subplots(len(panels), 1, figsize=(7.5, 2.6 + 2.2 * len(panels)), sharex=True, squeeze=False)
    for ax, panel, ylabel in zip(axes[:, 0], panels, ylabels):
        if isinstance(panel, ErrorPanel):
            panel.draw(ax, xlim)
        else:
            for ln in panel:
                ax.plot(*_shown(ln, xlim), ln.style, label=ln.label, **ln.kw)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[1]:
            ax.legend(loc="best", fontsize=8)
    if band is not None:
        c, w = band
        axes[0, 0].axhspan(c - w, c + w, color="tab:green", alpha=0.15, lw=0)
        for edge in (c - w, c + w):
            axes[0, 0].axhline(edge, color="tab:green", ls="--", lw=0.8)
    for x, label in marks:
        for ax in axes[:, 0]:
            ax.axvline(x, color="tab:red", ls=":", lw=1.0)
        axes[0, 0].annotate(label, (x, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                            textcoords="offset points", color="tab:red", fontsize=8)
    if xlim is not None:
        axes[0, 0].set_xlim(*xlim)
    if ylim is not None:
        axes[0, 0].set_ylim(*ylim)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(title)
    return save_figure(fig, path)


def semilogy_series(path, panels: Sequence[Sequence[Line]], *, title: str, ylabels: Sequence[str],
                    xlabel: str, logy: Sequence[bool] | None = None, hlines: Sequence[float | None] = ()) -> Path:
    """Stacked panels against an iteration or trial axis (whole-number ticks), optional log y."""
    fig, axes = subplots(len(panels), 1, figsize=(7.0, 2.4 + 2.2 * len(panels)), sharex=True, squeeze=False)
    logy = logy or [True] * len(panels)
    hl = list(hlines) + [None] * (len(panels) - len(hlines))
    for ax, lines, ylabel, lg, h in zip(axes[:, 0], panels, ylabels, logy, hl):
        for ln in lines:
            (ax.semilogy if lg else ax.plot)(ln.x, ln.y, ln.style, label=ln.label, **ln.kw)
        if h is not None:
            ax.axhline(h, color="0.4", ls="--", lw=0.8)
        ax.set_ylabel(ylabel)
        log_grid(ax, y=lg)
        if any(ln.label for ln in lines):
            ax.legend(loc="best", fontsize=8)
    axes[-1, 0].xaxis.set_major_locator(MaxNLocator(integer=True))  # trials and iterations are whole numbers
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(title)
    return save_figure(fig, path)
