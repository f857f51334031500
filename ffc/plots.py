"""Figures in the style of the paper's (PNG, headless).

Signals arrive in SI units; axes show micrometres, milliseconds and kHz.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["bode", "bode_coherence", "time_series", "semilogy_series", "Line"]

_DPI = 130


class Line:
    """One curve: x, y and how to draw it."""

    def __init__(self, x, y, label: str = "", style: str = "-", **kw):
        self.x, self.y, self.label, self.style, self.kw = np.asarray(x), np.asarray(y), label, style, kw


def save_figure(fig, path: Path) -> Path:
    """Write `fig` as a PNG at `path` (folders created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def bode(path, f_hz, responses: Sequence[tuple[str, np.ndarray]], *, title: str,
         db: bool = True, unwrap: bool = True, marks_hz: Iterable[float] = ()) -> Path:
    """Magnitude and phase of complex responses against frequency [Hz] (log axis)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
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
        ax.grid(True, which="both", alpha=0.3)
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
    fig, (ax1, ax2, ax4, ax3) = plt.subplots(4, 1, figsize=(7.5, 9.0), sharex=True,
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
        ax.grid(True, which="both", alpha=0.3)
    ax1.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def time_series(path, panels: Sequence[Sequence[Line]], *, title: str, ylabels: Sequence[str],
                xlabel: str = "time [ms]", band: tuple[float, float] | None = None,
                xlim: tuple[float, float] | None = None, marks: Sequence[tuple[float, str]] = (),
                ylim: tuple[float, float] | None = None) -> Path:
    """One or more stacked panels of curves sharing the time axis.

    `band` = (centre, half-width) draws the settling band on the first panel (its edges dashed);
    `marks` = (x, label) pairs draw labelled vertical lines on every panel (the settling instant);
    `ylim` limits the first panel.
    """
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 2.6 + 2.2 * len(panels)), sharex=True, squeeze=False)
    for ax, lines, ylabel in zip(axes[:, 0], panels, ylabels):
        for ln in lines:
            ax.plot(ln.x, ln.y, ln.style, label=ln.label, **ln.kw)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if any(ln.label for ln in lines):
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
    """Stacked panels against an iteration or trial axis, optional log y."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 2.4 + 2.2 * len(panels)), sharex=True, squeeze=False)
    logy = logy or [True] * len(panels)
    hl = list(hlines) + [None] * (len(panels) - len(hlines))
    for ax, lines, ylabel, lg, h in zip(axes[:, 0], panels, ylabels, logy, hl):
        for ln in lines:
            (ax.semilogy if lg else ax.plot)(ln.x, ln.y, ln.style, label=ln.label, **ln.kw)
        if h is not None:
            ax.axhline(h, color="0.4", ls="--", lw=0.8)
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        if any(ln.label for ln in lines):
            ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(title)
    return save_figure(fig, path)
