"""Regenerate the README's worked example inputs: a stage's identification record and a drive's first trial record.

The "real stage" is the test suite's two-mass vendor servo (tests/vendor/twomass_servo_slave.py: a motor and a
load on a stiff coupling under its own 20 kHz PID, 0.5 N of friction, a 10 nm encoder), built as an FMU and
driven through the co-simulation master; the drive is the tests' emulator (tests/drive_emulator.py: 50 kHz log,
37 us latency, offset, noise, 10 nm counts). Run from the repository root:

    python examples/make_examples.py

It writes examples/kestrel_sweep.csv (multisine at 20 kHz: time_s, input, output [m]) and
examples/kestrel_record_000.csv (time_s, counts: the drive's record of the first command of the README's
campaign). Deterministic: the same files every run.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import drive_emulator as emu  # noqa: E402

from ffc.cosim import drive, inspect_fmu  # noqa: E402
from ffc.fmus import build_script  # noqa: E402
from ffcore.excitation import multisine  # noqa: E402

#: the README's campaign (also what tests/test_examples.py runs)
IDENTIFY = ["--input", "input", "--output", "output", "--period-samples", "2048", "--settle-periods", "1",
            "--relative-degree", "2", "--order", "6", "--band", "0:3000", "--bootstrap", "0"]
INIT = ["--length", "200e-6", "--a-max", "200", "--tail", "25e-3", "--limits", "project", "--u-max", "300e-6",
        "--du-max", "0.5", "--d2u-max", "2000"]


def main() -> int:
    out = ROOT / "examples"
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_script(ROOT / "tests" / "vendor" / "twomass_servo_slave.py", tmp, name="KestrelTwoMass")
        info = inspect_fmu(fmu, role="plant", inputs=["pos_ref"], outputs=["pos_enc"])
        exc = multisine((0.0, 10e3), amplitude=200e-6, sample_rate_hz=20e3, period_samples=2048, n_periods=3,
                        settle_periods=1)
        y = drive(info, exc.u, exc.dt, plant_input="pos_ref", plant_output="pos_enc")
        with open(out / "kestrel_sweep.csv", "w", encoding="utf-8") as fh:
            fh.write("time_s,input,output\n")
            for t, u, v in zip(exc.time_s.tolist(), exc.u.tolist(), y.tolist()):
                fh.write(f"{t:.6f},{u:.9e},{v:.8e}\n")
        model = Path(tmp) / "kestrel.json"
        run = Path(tmp) / "run"
        subprocess.run([sys.executable, "-m", "ffc", "identify", "--data", str(out / "kestrel_sweep.csv"), *IDENTIFY,
                        "--out", str(model), "--quiet"], check=True)
        subprocess.run([sys.executable, "-m", "ffc", "trial", "init", "--model", str(model), *INIT, "--out", str(run)],
                       check=True, stdout=subprocess.DEVNULL)
        play = emu.fmu_player(fmu, plant_input="pos_ref", plant_output="pos_enc")
        emu.play_file(run / "command_000.csv", out / "kestrel_record_000.csv", play, emu.Drive(seed=0, hold_s=10e-3))
    print(f"wrote {out / 'kestrel_sweep.csv'} and {out / 'kestrel_record_000.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
