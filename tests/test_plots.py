"""Figures (ffc.plots): the error panel zoomed on the settling band, and the parallel renderer."""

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
