"""What a finished sweep says: population statistics, figures and report.md.

* :func:`statistics`: outcome counts; per trial k (k = 0 is the feedforward
  alone) the fraction of the population settled within +-epsilon *by* trial k
  (some trial j <= k settled: the command of that trial is available, and the
  divergence guard keeps the best one) and *at* trial k (trial k itself
  settles; a case that stopped before trial k, diverged or failed, does not);
  the distribution of final settling times.
* :func:`figures`: the distribution of final settling times (histogram), the
  final settling time over two swept parameters (a heat map of the median
  over the other parameters on a grid, a scatter for Latin hypercube samples)
  and the trial-by-trial convergence envelope of max |y - y*| (median,
  10-90 % and min-max bands) with the fraction settled per trial.
* :func:`render_report`: report.md, whose first paragraph is the summary.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from ..plots import save_figure  # noqa: E402
from .rows import OUTCOMES  # noqa: E402

__all__ = ["Statistics", "statistics", "figures", "render_report", "pick_heatmap_axes"]

UM, MS = 1e6, 1e3


@dataclass(frozen=True)
class Statistics:
    n: int
    counts: dict                 # outcome -> number of cases
    settled_by_trial: list       # fraction of all cases with a settled trial j <= k, k = 0..K
    settled_at_trial: list       # fraction of all cases whose trial k settles
    final_settle_s: np.ndarray   # final settling times of the settled cases [s]
    max_error_m: np.ndarray      # (cases, trials) max |y - y*| [m], NaN after a case stopped
    settle_s: np.ndarray         # (cases, trials) settling time [s], NaN: not settled / not played


def statistics(rows: Sequence[dict], n_trials: int) -> Statistics:
    n = len(rows)
    counts = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
    err = np.full((n, n_trials), np.nan)
    st = np.full((n, n_trials), np.nan)
    for i, r in enumerate(rows):
        for k, h in enumerate(r["history"][:n_trials]):
            s, e = h[0], h[1]
            holds = h[3] if len(h) > 3 else None    # rows written before the hold rule have no verdict
            err[i, k] = np.nan if e is None else e
            st[i, k] = np.nan if s is None or holds is False else s
    ok = np.isfinite(st)
    at = [float(np.mean(ok[:, k])) if n else 0.0 for k in range(n_trials)]
    by = [float(np.mean(np.any(ok[:, :k + 1], axis=1))) if n else 0.0 for k in range(n_trials)]
    final = np.array([r["settle_s"] for r in rows if r["outcome"] == "settled"], dtype=float)
    return Statistics(n, counts, by, at, final, err, st)



def pick_heatmap_axes(dims: Sequence, requested: Sequence[str] | None = None) -> tuple[str, str] | None:
    """The two swept numeric parameters of the heat map: `requested`, else the first two."""
    numeric = [d.name for d in dims if _numeric_dim(d)]
    if requested:
        return tuple(requested)
    return (numeric[0], numeric[1]) if len(numeric) >= 2 else None


def _numeric_dim(d) -> bool:
    vals = getattr(d, "values", None)
    if vals is None:
        return True
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals) and len(vals) >= 2


def figures(stage_file, rows: Sequence[dict], stats: Statistics, *, epsilon_m: float, dt: float,
            axes: tuple[str, str] | None, grid_sampling: bool) -> list[Path]:
    """Write the figures through `stage_file(relative) -> path`; returns their paths.

    `dt` is the sample period [s]: settling times are whole samples, and the histogram's bins are too.
    """
    out = [_histogram(stage_file("figures/settling_distribution.png"), stats, dt)]
    if axes is not None:
        out.append(_heatmap(stage_file("figures/settling_heatmap.png"), rows, axes, grid_sampling))
    out.append(_envelope(stage_file("figures/convergence_envelope.png"), stats, epsilon_m))
    return out


def _histogram(path, stats: Statistics, dt: float) -> Path:
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    t = stats.final_settle_s * MS
    if t.size:
        # one bin per sample period (settling times are whole samples), at most 60 bins
        k = np.round(stats.final_settle_s / dt)
        step = max(1, int(np.ceil((k.max() - k.min() + 1) / 60)))
        edges = (np.arange(k.min(), k.max() + step + 1, step) - 0.5) * dt * MS
        ax.hist(t, bins=edges, color="tab:blue", alpha=0.8)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.axvline(float(np.median(t)), color="k", ls="--", lw=0.8, label=f"median {np.median(t):.3f} ms")
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no case settled", transform=ax.transAxes, ha="center")
    c = stats.counts
    ax.set_title(f"Final settling time: {c['settled']} of {stats.n} settled "
                 f"({c['not settled']} not settled, {c['diverged']} diverged, {c['failed']} failed)", fontsize=9)
    ax.set_xlabel("settling time of the last trial [ms]")
    ax.set_ylabel("cases")
    ax.grid(True, alpha=0.3)
    return save_figure(fig, path, tight=True)


def _heatmap(path, rows, axes, grid_sampling: bool) -> Path:
    xn, yn = axes
    x = np.array([float(r["values"][xn]) for r in rows])
    y = np.array([float(r["values"][yn]) for r in rows])
    s = np.array([np.nan if r["outcome"] != "settled" else r["settle_s"] * MS for r in rows], dtype=float)
    outcome = np.array([r["outcome"] for r in rows])
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    xs, ys = np.unique(x), np.unique(y)
    if grid_sampling and xs.size * ys.size <= 4096:
        med = np.full((ys.size, xs.size), np.nan)
        notes = {}
        for i, yv in enumerate(ys):
            for j, xv in enumerate(xs):
                sel = (x == xv) & (y == yv)
                cell = s[sel]
                if np.any(np.isfinite(cell)):
                    med[i, j] = np.nanmedian(cell)
                other = [o for o in OUTCOMES if o != "settled" and np.any(outcome[sel] == o)]
                if other:  # name what the cell's cases that did not settle did
                    notes[i, j] = "\n".join(o if sel.sum() == 1 else f"{np.sum(outcome[sel] == o)} {o}"
                                            for o in other)
        mesh = ax.pcolormesh(np.arange(xs.size + 1) - 0.5, np.arange(ys.size + 1) - 0.5,
                             np.ma.masked_invalid(med), cmap="viridis", shading="flat")
        ax.set_facecolor("0.75")
        for (i, j), text in notes.items():
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color="k")
        ax.set_xticks(range(xs.size), [f"{v:.4g}" for v in xs], rotation=45 if xs.size > 6 else 0)
        ax.set_yticks(range(ys.size), [f"{v:.4g}" for v in ys])
        label = "median settling time of the last trial [ms]"
    else:
        ok = np.isfinite(s)
        mesh = ax.scatter(x[ok], y[ok], c=s[ok], cmap="viridis", s=24)
        for o, marker, color in (("not settled", "x", "tab:red"), ("diverged", "^", "tab:orange"),
                                 ("failed", "s", "k")):
            sel = outcome == o
            if np.any(sel):
                ax.scatter(x[sel], y[sel], marker=marker, color=color, s=24, label=o)
        if np.any(~ok):
            ax.legend(loc="best", fontsize=8)
        label = "settling time of the last trial [ms]"
    fig.colorbar(mesh, ax=ax, label=label)
    ax.set_xlabel(xn)
    ax.set_ylabel(yn)
    ax.set_title(f"Settling time over {xn} and {yn} (grey: no case of the cell settled)" if grid_sampling
                 else f"Settling time over {xn} and {yn}", fontsize=9)
    return save_figure(fig, path, tight=True)


def _envelope(path, stats: Statistics, epsilon_m: float) -> Path:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.4), sharex=True)
    e = stats.max_error_m * UM
    k = np.arange(e.shape[1])
    with warnings.catch_warnings():  # a trial that no case reached is all NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        lo, hi = np.nanmin(e, axis=0), np.nanmax(e, axis=0)
        p10, p50, p90 = (np.nanpercentile(e, q, axis=0) for q in (10, 50, 90))
    ax1.fill_between(k, lo, hi, color="tab:blue", alpha=0.15, lw=0, label="min - max")
    ax1.fill_between(k, p10, p90, color="tab:blue", alpha=0.35, lw=0, label="10 - 90 %")
    ax1.semilogy(k, p50, "o-", color="tab:blue", label="median")
    ax1.axhline(epsilon_m * UM, color="0.4", ls="--", lw=0.8, label="epsilon")
    ax1.set_ylabel("max |y - y*| [um]")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(loc="best", fontsize=8)
    ax1.set_title(f"Convergence over the population ({stats.n} cases; a case that stopped is left out after its "
                  "last trial)", fontsize=9)
    ax2.plot(k, 100 * np.asarray(stats.settled_by_trial), "s-", color="tab:green", label="by trial k")
    ax2.plot(k, 100 * np.asarray(stats.settled_at_trial), "o--", color="tab:orange", label="at trial k")
    ax2.legend(loc="best", fontsize=8)
    ax2.set_ylim(-3, 103)
    ax2.set_ylabel(f"settled within +-{epsilon_m * UM:g} um [%]")
    ax2.set_xlabel("trial (0 = feedforward alone)")
    ax2.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax2.grid(True, alpha=0.3)
    return save_figure(fig, path, tight=True)


def _ms(x: float) -> str:
    return f"{x * MS:.3f} ms"


def summary_paragraph(stats: Statistics, describe: dict) -> str:
    """The report's first paragraph: the fraction of the population settled within epsilon by trial k."""
    s = describe["settings"]
    eps_um = s["epsilon_m"] * UM
    swept = ", ".join(d["name"] for d in describe["dims"]) or "no parameter"
    how = (f"a grid over {swept}" if describe["sampling"] == "grid"
           else f"{describe['samples']} Latin hypercube samples (seed {describe['seed']}) over {swept}")
    plant = ("the built-in stage (" + describe.get("base", "") + " defaults)" if describe["kind"] == "builtin"
             else f"the vendor FMU {Path(describe['fmu']['plant']).name}")
    f, at = stats.settled_by_trial, stats.settled_at_trial
    n = stats.n
    ff = (f"the {s['design']} feedforward" if "design" not in [d["name"] for d in describe["dims"]]
          else "each case's feedforward")
    parts = [f"Over {n} cases ({how}; {plant}), {ff} alone (trial 0) settles within "
             f"+-{eps_um:g} um in {100 * f[0]:.0f} % of the population"]
    if len(f) > 1:
        k_best = f.index(max(f))
        parts.append(f"; with learning, {100 * f[k_best]:.0f} % have settled by trial {k_best}, and the last "
                     f"trial ({len(f) - 1}) settles in {100 * at[-1]:.0f} %")
    t = stats.final_settle_s
    if t.size:
        parts.append(f". Final settling time of the {t.size} settled cases: median {_ms(np.median(t))}, 90th percentile "
                     f"{_ms(np.percentile(t, 90))}, worst {_ms(t.max())}")
    c = stats.counts
    parts.append(f". {c['not settled']} case(s) did not settle, {c['diverged']} diverged (stopped by the "
                 f"divergence guard) and {c['failed']} failed with an error.")
    return "".join(parts)


def render_report(stats: Statistics, rows: Sequence[dict], describe: dict, figs: Sequence[str]) -> str:
    lines = ["# Robustness sweep", "", summary_paragraph(stats, describe), "",
             "## Fraction of the population settled within epsilon, per trial", "",
             "| trial k | settled by trial k | fraction | trial k settles | fraction |", "|---|---|---|---|---|"]
    for k, (fr, fa) in enumerate(zip(stats.settled_by_trial, stats.settled_at_trial)):
        lines.append(f"| {k}{' (feedforward)' if k == 0 else ''} | {round(fr * stats.n)} of {stats.n} | "
                     f"{100 * fr:.1f} % | {round(fa * stats.n)} of {stats.n} | {100 * fa:.1f} % |")
    lines += ["", "By trial k: some trial j <= k settled (its command is available; the divergence guard keeps "
              "the best one). Trial k settles: the output of trial k itself; a case that stopped before trial k "
              "(diverged, failed) does not.", "",
              "## Outcomes", "", "| outcome | cases |", "|---|---|"]
    lines += [f"| {o} | {stats.counts[o]} |" for o in OUTCOMES]
    failed = [r for r in rows if r["outcome"] == "failed"]
    if failed:
        lines += ["", "Failed cases (first 20):", ""]
        for r in sorted(failed, key=lambda r: r["index"])[:20]:
            vals = ", ".join(f"{k}={v!r}" for k, v in r["values"].items())
            lines.append(f"- case {r['index']} ({vals}): {r['error_type']}: {r['error']}")
    lines += ["", "## Figures", ""] + [f"![{Path(f).stem}]({f})" for f in figs]
    lines += ["", "## Sweep", "", "| swept parameter | values |", "|---|---|"]
    for d in describe["dims"]:
        vals = (", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in d["values"]) if "values" in d
                else f"{d['low']:.6g} .. {d['high']:.6g}{' (integers)' if d['integer'] else ''}")
        lines.append(f"| {d['name']} | {vals} |")
    lines += ["", "Fixed settings: " + ", ".join(f"{k} = {v!r}" for k, v in describe["settings"].items()
                                                  if k not in [d["name"] for d in describe["dims"]]) + "."]
    if describe.get("fixed"):
        lines.append("Fixed plant parameters: " + ", ".join(f"{k} = {v!r}" for k, v in describe["fixed"].items()) + ".")
    lines.append(f"Model: {describe['model']}.")
    lines += ["", "Table: results.csv (one row per case; per trial k the columns settle_s_k, max_abs_error_m_k, "
              "rms_error_m_k; SI units)."]
    return "\n".join(lines) + "\n"
