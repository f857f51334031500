#!/usr/bin/env python3
"""Write examples/measured.csv: the "measured" record of the README's ``ffc identify --data`` example.

A PD position loop -- a 0.5 kg carriage, kp and kd placing the closed loop at 300 Hz with damping
0.7 -- whose command-to-encoder response T(s) = (kd s + kp) / (m s^2 + kd s + kp) is sampled at
20 kHz with a zero-order hold (scipy.signal, independent of ffcore), driven by ffcore's full-band
Schroeder multisine (1024 samples per period, 1 settling + 3 measured periods), with seeded
encoder noise 60 dB below the output. Deterministic: running it again writes the same file.

    python examples/make_measured.py
"""

from pathlib import Path

import numpy as np
from scipy.signal import cont2discrete, lfilter

from ffcore.excitation import multisine

FS = 20e3
P, SETTLE, PERIODS = 1024, 1, 3
MASS, F_N, ZETA = 0.5, 300.0, 0.7


def record():
    wn = 2 * np.pi * F_N
    kp, kd = MASS * wn ** 2, 2 * ZETA * wn * MASS
    b, a, _ = cont2discrete(([kd, kp], [MASS, kd, kp]), 1 / FS, method="zoh")
    exc = multisine((0.0, FS / 2), amplitude=1e-4, sample_rate_hz=FS, period_samples=P, n_periods=PERIODS,
                    settle_periods=SETTLE, seed=0)
    y = lfilter(np.ravel(b), a, exc.u)
    y = y + np.random.default_rng(2004).normal(0.0, np.sqrt(np.mean(y ** 2)) / 1000, y.size)   # 60 dB
    return exc.u, y


def main(path=Path(__file__).with_name("measured.csv")):
    u, y = record()
    lines = ["# a PD position loop (0.5 kg, 300 Hz, damping 0.7) sampled at 20 kHz, 60 dB encoder noise",
             "# made by examples/make_measured.py",
             f"# period_samples: {P}", f"# settle_periods: {SETTLE}", "u,y"]
    lines += [f"{a:.9g},{b:.9g}" for a, b in zip(u, y)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


if __name__ == "__main__":
    print(main())
