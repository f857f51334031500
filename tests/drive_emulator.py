"""A drive emulator for the tests: plays ``command_k.csv`` on a plant and logs the encoder as a drive would.

What a real drive does, and ffc trial must cope with (issue 13 item 5):

* the command table is played at its own rate (100 kHz: one position command per 10 us, its last value held
  after the table ends), the encoder logged at another (50 kHz), from a start of the drive's choosing (here
  0.2 ms before the command starts: pre-trigger);
* the log lags the command by an unknown delay (3.7 command samples = 37 us), the encoder's zero is not the
  command's (a constant offset), the encoder is quantised (10 nm) and noisy (seeded), and the drive writes
  counts, not metres (the scale is the encoder's resolution).

The latency is applied exactly: on the built-in stage (:class:`ffcore.plant.PhysicalPlant`, its clock exact for
any delay) as its input delay, on a servo FMU (through the co-simulation master, :func:`ffc.cosim.drive`) on a
grid ten times finer than the command (1 us, the 37 us a whole number of steps). The log instants fall on the
command grid (every second sample), so nothing is interpolated. Nothing here comes from ffc trial's alignment.

Command line: ``python tests/drive_emulator.py COMMAND.csv RECORD.csv [--fmu PLANT.fmu --input NAME --output NAME]``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: the emulated drive (SI units)
COMMAND_RATE_HZ = 100e3
LOG_RATE_HZ = 50e3
DELAY_SAMPLES = 3.7              # command samples
QUANTUM_M = 10e-9               # encoder resolution = the count's scale
OFFSET_M = 123.456e-6            # encoder zero
NOISE_STD_M = 3e-9
PRETRIGGER_S = 0.2e-3
FINE = 10                        # plant sub-steps per command sample


@dataclass(frozen=True)
class Drive:
    """One emulated drive; `hold_s` is how long it keeps logging after the table ends."""

    delay_samples: float = DELAY_SAMPLES
    log_rate_hz: float = LOG_RATE_HZ
    quantum_m: float = QUANTUM_M
    offset_m: float = OFFSET_M
    noise_std_m: float = NOISE_STD_M
    pretrigger_s: float = PRETRIGGER_S
    hold_s: float = 20e-3
    seed: int = 0

    def record(self, command: np.ndarray, play, *, trial: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(time_s, counts) of `command` played by `play(u, dt, delay_s) -> y`.

        `play` applies the command table u (sample k from k dt, its last value held) to the stage with the drive's
        latency `delay_s` and returns the stage's position at every k dt.
        """
        dt = 1.0 / COMMAND_RATE_HZ
        u = np.asarray(command, dtype=float)
        n = u.size + int(math.ceil(self.hold_s / dt))
        y = np.asarray(play(np.concatenate([u, np.full(n - u.size, u[-1])]), dt, self.delay_samples * dt))
        every = int(round(COMMAND_RATE_HZ / self.log_rate_hz))
        pre = int(round(self.pretrigger_s / dt))
        pos = np.concatenate([np.zeros(pre), y])[::every]          # at rest before the trigger
        t_log = (np.arange(pos.size) * every - pre) * dt
        rng = np.random.default_rng([self.seed, trial])
        counts = np.round((pos + self.offset_m + rng.normal(0.0, self.noise_std_m, pos.size)) / self.quantum_m)
        return t_log, counts


def builtin_player(params=None, model=None):
    """play(u, dt, delay) on the built-in stage (HARDWARE_LIKE unless `params`); the latency as its input delay."""
    from ffcore import ContinuousModel, load_model
    from ffcore.plant import HARDWARE_LIKE, PhysicalPlant

    params = params or HARDWARE_LIKE
    cont = ContinuousModel.from_data(model or load_model())

    def play(u, dt, delay):
        plant = PhysicalPlant(cont, params.with_values(input_delay_s=params.input_delay_s + delay))
        return plant.simulate(u, dt).true_position

    return play


def fmu_player(fmu: str | Path, *, plant_input: str, plant_output: str, plant_params: dict | None = None):
    """play(u, dt, delay) on a servo FMU through the co-simulation master, on a grid ten times finer (the latency
    a whole number of its steps)."""
    from ffc.cosim import drive, inspect_fmu

    info = inspect_fmu(fmu, role="plant", inputs=[plant_input], outputs=[plant_output])

    def play(u, dt, delay):
        h = dt / FINE
        lag = int(round(delay / h))
        fine = np.concatenate([np.zeros(lag), np.repeat(u, FINE)])[:u.size * FINE]
        y = drive(info, fine, h, plant_input=plant_input, plant_output=plant_output, plant_params=plant_params)
        return y[::FINE]

    return play


def read_command(path) -> np.ndarray:
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 1]


def write_record(path, t, counts) -> Path:
    path = Path(path)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("time_s,counts\n")
        for a, b in zip(t.tolist(), counts.astype(np.int64).tolist()):
            fh.write(f"{a!r},{b}\n")
    return path


def play_file(command_csv, record_csv, play, drive: Drive = Drive(), *, trial: int = 0) -> Path:
    """Read `command_csv`, play it, write the drive's record (``time_s,counts``) to `record_csv`."""
    t, counts = drive.record(read_command(command_csv), play, trial=trial)
    return write_record(record_csv, t, counts)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("command")
    p.add_argument("record")
    p.add_argument("--fmu", default=None)
    p.add_argument("--input", default="pos_ref")
    p.add_argument("--output", default="pos_enc")
    p.add_argument("--hold", type=float, default=20e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trial", type=int, default=0)
    a = p.parse_args(argv)
    play = builtin_player() if a.fmu is None else fmu_player(a.fmu, plant_input=a.input, plant_output=a.output)
    play_file(a.command, a.record, play, Drive(hold_s=a.hold, seed=a.seed), trial=a.trial)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
