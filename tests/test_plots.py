"""Figures (ffc.plots): the error panel zoomed on the settling band, the parallel renderer, reused figures and\nticks made only where shown."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ffc import plots  # noqa: E402


def test_error_panel_shows_the_band_and_the_settling_instants():
    t = np.linspace(0.0, 2.0, 201)
    err = -500.0 * np.exp(-5 * t)                 # y - y_d [um]: from -500 um into the band
    panel = plots.ErrorPanel([plots.Line(t, err, "y - y_d")], epsilon=1.0,
                             settles=[plots.Settle(1.25, "settles 1.250 ms", "C0"), plots.Settle(None, "plant")])
    fig, ax = plt.subplots()
    panel.draw(ax, (0.0, 1.5))
    assert ax.get_ylim() == pytest.approx((-plots.ERROR_ZOOM, plots.ERROR_ZOOM))   # a few epsilon, not -500..0
    def y_extent(patch):   # axhspan: a Rectangle (matplotlib >= 3.9) or a Polygon
        if hasattr(patch, "get_height"):
            return sorted([patch.get_y(), patch.get_y() + patch.get_height()])
        return sorted({y for _, y in patch.get_xy()})

    band = [p for p in ax.patches if np.allclose(y_extent(p), [-1.0, 1.0])]
    assert band, "the +-epsilon band is drawn"
    vlines = [ln for ln in ax.lines if len(ln.get_xdata()) and np.all(np.asarray(ln.get_xdata()) == 1.25)]
    assert len(vlines) == 1 and vlines[0].get_label() == "settles 1.250 ms"
    labels = [ln.get_label() for ln in ax.lines]
    assert "plant: not settled" in labels and "y - y_d" in labels
    curve = next(ln for ln in ax.lines if ln.get_label() == "y - y_d")
    assert np.asarray(curve.get_xdata()).max() <= 1.5 + 0.01 + 1e-12   # cut to the window (one sample beyond)
    plt.close(fig)


def _job(path, k):
    def draw():
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1], [0, k])
        return plots.save_figure(fig, path)
    return draw


def test_render_keeps_the_order_and_draws_the_same_files(tmp_path):
    jobs = [_job(tmp_path / "par" / f"f{k}.png", k) for k in range(5)]
    paths = plots.render(jobs, workers=2, first=[4])
    assert [p.name for p in paths] == [f"f{k}.png" for k in range(5)]
    serial = plots.render([_job(tmp_path / "ser" / f"f{k}.png", k) for k in range(5)], workers=1)
    for a, b in zip(paths, serial):
        assert a.read_bytes() == b.read_bytes()   # forked workers draw exactly what this process draws


# --- figures reused with their tick objects (plots.subplots), ticks only where shown -------------------------

def _figure_set(k):
    """Figures of every layout plots draws, their content varied with k (limits, scales, legends, marks)."""
    t = np.linspace(0.0, 2.0 + k, 400)
    f = np.logspace(1, 4.5 - 0.5 * k, 300)
    h = 1.0 / (1.0 + 1j * f / (300.0 * (k + 1)))
    yield lambda p: plots.time_series(p, [[plots.Line(t, np.sin(3 * t) * 100 * (k + 1), "a"),
                                           plots.Line(t, np.cos(t), "b", "--")]],
                                      title=f"one panel {k}", ylabels=["[um]"], xlim=None if k else (-0.2, 1.5))
    yield lambda p: plots.time_series(p, [[plots.Line(t, 500 * (1 - np.exp(-4 * t)), "y")],
                                          plots.ErrorPanel([plots.Line(t, -500 * np.exp(-4 * t), "y - y_d")],
                                                           epsilon=1.0, settles=[plots.Settle(1.3 + k, "s", "C0")])],
                                      title=f"two {k}", ylabels=["p", "e"], band=(500, 1) if k else None,
                                      marks=[(1.0, "m")] if not k else (), ylim=(0, 600) if k else None)
    yield lambda p: plots.bode(p, f, [("G", h), ("H", h * (1 + 0.1 * k))], title=f"bode {k}",
                               marks_hz=[1e3] if k else (), db=bool(k))
    yield lambda p: plots.semilogy_series(p, [[plots.Line(range(6), np.geomspace(100, 1 + k, 6), "e", "o-")],
                                              [plots.Line(range(6), np.arange(6.0) + k, "s", "s--")]],
                                          title=f"semilogy {k}", ylabels=["e", "s"], xlabel="trial",
                                          logy=[True, bool(k)], hlines=[1.0, None])
    yield lambda p: plots.bode_coherence(p, f, [("H1", h), ("model", h * 1.01)], np.linspace(0.5, 1, f.size),
                                         title=f"coherence {k}", band_hz=(20.0, 2e3) if k else None)


def test_a_reused_figure_is_byte_for_byte_a_new_one(tmp_path):
    """Oracle: the same figure drawn on a new matplotlib figure. Each layout is first drawn with other
    content (other scales, limits, legends, bands and marks), then reused for the figure compared."""
    plots.release_figures()
    for i, (primer, figure) in enumerate(zip(_figure_set(1), _figure_set(0))):
        plots.release_figures()
        figure(tmp_path / f"new{i}.png")
        plots.release_figures()
        primer(tmp_path / f"primer{i}.png")
        assert plots._FREE, "the primer's figure went back to the pool"
        figure(tmp_path / f"reused{i}.png")
        assert (tmp_path / f"reused{i}.png").read_bytes() == (tmp_path / f"new{i}.png").read_bytes(), i
    plots.release_figures()


def test_figures_with_figure_level_text_are_not_reused(tmp_path):
    plots.release_figures()
    fig, ax = plots.subplots(1, 1, figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    fig.suptitle("a title above the axes")
    plots.save_figure(fig, tmp_path / "a.png")
    fig2, _ = plots.subplots(1, 1, figsize=(3, 2))
    assert fig2 is not fig and not fig2.texts
    plots.save_figure(fig2, tmp_path / "b.png")
    fig3, _ = plots.subplots(1, 1, figsize=(3, 2))
    assert fig3 is fig2                                # no figure-level artist: reused
    plots.release_figures()


def test_ticks_are_made_only_where_shown_and_the_figure_is_the_same(tmp_path, monkeypatch):
    """Oracle: matplotlib's own locators (every tick they return made, those in view drawn)."""
    for name in ("plain", "pruned"):
        if name == "plain":
            monkeypatch.setattr(plots, "_shown_ticks", lambda fig: None)
        else:
            monkeypatch.undo()
        for i, figure in enumerate(_figure_set(0)):
            plots.release_figures()
            figure(tmp_path / f"{name}{i}.png")
    for i in range(5):
        assert (tmp_path / f"plain{i}.png").read_bytes() == (tmp_path / f"pruned{i}.png").read_bytes(), i
    plots.release_figures()


def test_pruned_locators_make_fewer_ticks():
    fig, ax = plots.subplots(1, 1, figsize=(4, 3))
    ax.plot([0.03, 0.97], [0.1, 7.3])                   # AutoLocator returns ticks beyond both ends here
    ax.set_xscale("log")
    fig.canvas.draw()
    plain = len(ax.xaxis.majorTicks) + len(ax.yaxis.majorTicks) + len(ax.xaxis.minorTicks)
    shown = [loc for axis in (ax.xaxis, ax.yaxis) for loc in axis.get_majorticklocs()
             if min(axis.get_view_interval()) <= loc <= max(axis.get_view_interval())]
    fig2, ax2 = plots.subplots(1, 1, figsize=(4, 3.01))
    ax2.plot([0.03, 0.97], [0.1, 7.3])
    ax2.set_xscale("log")
    plots._shown_ticks(fig2)
    fig2.canvas.draw()
    pruned = len(ax2.xaxis.majorTicks) + len(ax2.yaxis.majorTicks) + len(ax2.xaxis.minorTicks)
    assert pruned < plain
    assert len(ax2.xaxis.majorTicks) + len(ax2.yaxis.majorTicks) == len(shown)


@pytest.mark.parametrize("layout, margins, scale", [((3, 1), None, 1.0), ((3, 1), None, 12345.6),
                                                    ((3, 1), None, -0.0123), ((2, 3), (0.75, 0.15, 0.7, 0.5), 3.0)])
def test_axis_labels_sit_clear_of_the_tick_labels_and_inside_the_figure(tmp_path, layout, margins, scale):
    """The labels are placed at fixed distances (not measured against the tick labels): checked against the
    drawn tick labels' boxes, on stacked panels with narrow and wide tick labels (-0.0150: seven characters)
    and on a grid with the learning comparison's narrower margins."""
    plots.release_figures()
    t = np.linspace(0, 3, 50)
    fig, axes = plots.subplots(*layout, figsize=(3.5 * layout[1], 2.5 * layout[0]), squeeze=False, sharex=True)
    for ax in axes.ravel():
        ax.plot(t, scale * np.sin(t) - scale * 0.5)
        ax.set_ylabel("position [um]")
        ax.set_xlabel("time [ms]")
    plots.save_figure(fig, tmp_path / f"labels{layout}.png", margins=margins)
    r = fig.canvas.get_renderer()
    width = fig.bbox.width
    for ax in axes.ravel():
        ticks_y = [tk.label1.get_window_extent(r) for tk in ax.yaxis.get_major_ticks()
                   if tk.label1.get_visible() and tk.label1.get_text()]
        ylab = ax.yaxis.label.get_window_extent(r)
        assert ticks_y and ylab.x1 < min(b.x0 for b in ticks_y) and ylab.x0 >= 0 and ylab.x1 <= width
        ticks_x = [tk.label1.get_window_extent(r) for tk in ax.xaxis.get_major_ticks()
                   if tk.label1.get_visible() and tk.label1.get_text()]
        if ticks_x:                                # the bottom panels (shared x: the others' are hidden)
            xlab = ax.xaxis.label.get_window_extent(r)
            assert xlab.y1 < min(b.y0 for b in ticks_x) and xlab.y0 >= 0
    plots.release_figures()
