"""The files ``ffc identify`` writes: the model, the frequency response, Fig. 3 and Fig. 4.

Fig. 4's plant curve is the FMU's own step (run through the master) or, for a
record, the cumulative sum of the measured impulse response (the data's own
step response, no model in between).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ffcore import ContinuousModel, ModelData, zoh
from ffcore.frf import FrequencyResponse

from .. import plots
from ..csvio import write_columns

__all__ = ["output_files", "discrete", "model_fit", "model_step", "write_frf_csv", "bode_figure", "step_figure"]


def output_files(out: Path, step_m: float) -> dict[str, Path]:
    """The files one ``ffc identify --out MODEL.json`` writes, beside MODEL.json."""
    out = Path(out)
    stem = out.stem
    return {
        "model": out,
        "frf": out.with_name(f"{stem}_frf.csv"),
        "bode": out.with_name(f"{stem}_fig03_bode.png"),
        "step": out.with_name(f"{stem}_fig04_step_{step_m * 1e6:g}um.png"),
        "partial": out.with_name(f"{stem}_partial.csv"),
    }


def model_fit(frf: FrequencyResponse, model_d, *, min_coherence: float, band_hz) -> tuple[float, float]:
    """max and RMS of |G_d - H1| / |H1| over the trusted bins, G_d the saved model's ZOH (NaN if none).

    This is the model the file holds, re-sampled: with relative degree >= 2 the zeros ERA
    dropped are gone from it, so it can differ from the realization ``identify`` reports on.
    """
    mask = frf.trusted(min_coherence, band_hz)
    if not mask.any():
        return float("nan"), float("nan")
    H = frf.response[mask]
    err = np.abs(model_d.freqresp(frf.f_hz[mask]) - H) / np.abs(H)
    return float(np.max(err)), float(np.sqrt(np.mean(err ** 2)))


def write_frf_csv(path: Path, frf: FrequencyResponse, model_d) -> Path:
    """f_hz, magnitude, phase_deg, coherence, real, imag (+ the model's magnitude and phase) per excited bin."""
    ok = frf.excited
    f, H = frf.f_hz[ok], frf.response[ok]
    G = model_d.freqresp(f)
    return write_columns(path, ["f_hz", "magnitude", "phase_deg", "coherence", "real", "imag",
                                "model_magnitude", "model_phase_deg"],
                         [f, np.abs(H), frf.phase_deg[ok], frf.coherence[ok], H.real, H.imag,
                          np.abs(G), np.degrees(np.unwrap(np.angle(G)))])


def bode_figure(path: Path, frf: FrequencyResponse, models: list[tuple[str, object]], *, band_hz, title: str,
                min_coherence: float) -> Path:
    ok = frf.excited & (frf.f_hz > 0)
    f = frf.f_hz[ok]
    curves = [("measurement (H1)", frf.response[ok])] + [(label, m.freqresp(f)) for label, m in models]
    return plots.bode_coherence(path, f, curves, frf.coherence[ok], title=title, band_hz=band_hz,
                                min_coherence=min_coherence)


def step_figure(path: Path, t: np.ndarray, lines: list[tuple[str, np.ndarray]], *, step_m: float, title: str) -> Path:
    """Top: the plant's and the models' responses; bottom: each model minus the plant."""
    styles = ["-", "--", ":", "-."]
    panel = [plots.Line(t * 1e3, y * 1e6, label, styles[i % len(styles)]) for i, (label, y) in enumerate(lines)]
    plant = lines[0][1]
    diff = [plots.Line(t * 1e3, (y - plant) * 1e6, label, styles[i % len(styles)], color=f"C{i}")
            for i, (label, y) in enumerate(lines) if i > 0]
    return plots.time_series(path, [panel, diff], title=title,
                             ylabels=["position [um]", f"model - {lines[0][0].split(' ')[0]} [um]"])


def discrete(model: ModelData, sample_rate_hz: float):
    return zoh(ContinuousModel.from_data(model), sample_rate_hz)


def model_step(model_d, u: np.ndarray) -> np.ndarray:
    """Fig. 4's model curve: the ZOH model's response to `u` by its state-space recursion.

    A few hundred samples: the recursion costs a millisecond, where the SOS route
    (:meth:`~ffcore.DiscreteModel.simulate`, the same response to rounding) would import
    scipy.signal for it alone (about a second, docs/benchmarks.md section identify_speed).
    """
    return model_d.simulate_ss(u)
