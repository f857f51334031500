"""``ffc identify``: sweep a plant FMU (or read a measured record), ERA, model file and the paper's figures.

The work is :func:`ffc.identification.run_identification`; this module is the command line.

Semantics of the frequency options (documented in ``--help`` and docs/design/identification.md):

* The excitation always covers the full band (0, fs / 2): ERA by inverse FFT
  needs every DFT bin up to Nyquist (:func:`ffcore.era.impulse_from_frf`), and
  the least-squares route needs an input with energy everywhere too.
* ``--band LOW:HIGH`` is the band where the fit is judged and reported (the
  fit error in the summary and the model file, the shaded band of Fig. 3).
  It must lie below Nyquist.
"""

from __future__ import annotations

from ffcore.spec import HANKEL_SIZE, PLANT_INPUT, PLANT_OUTPUT

from ..common import add_quiet_option, int_at_least, positive_float
from ..progress import Progress
from ..outdir import FILE


def register(sub) -> None:
    p = sub.add_parser(
        "identify", help="identify a pole/zero model from a plant FMU (sine sweep) or a measured record",
        description="Run a full-band multisine on a plant FMU through the co-simulation master (or read a measured "
                    "record with --data), estimate the frequency response with coherence, fit a model by ERA and "
                    "write MODEL.json (ffcore.model/1), MODEL_frf.csv, MODEL_fig03_bode.png (measurement vs model) "
                    "and MODEL_fig04_step_27um.png (step of plant and model), all or nothing. While the sweep runs "
                    "its record is kept in MODEL_partial.csv (removed on success; kept if interrupted or failed).",
)
    p.add_argument("plant", nargs="?", metavar="PLANT.fmu", help="plant FMU (co-simulation, FMI 2 or 3)")
    p.add_argument("--data", metavar="FILE.csv", help="measured record instead of an FMU: columns time_s, input, "
                                                       "output (names via --input/--output)")
    p.add_argument("--out", metavar="MODEL.json", required=True, help="model file to write (other files beside it)")
    p.add_argument("--input", metavar="NAME", help="FMU input variable / CSV input column "
                                                   f"(default {PLANT_INPUT} for an FMU, input for --data)")
    p.add_argument("--output", metavar="NAME", help="FMU output variable / CSV output column "
                                                    f"(default {PLANT_OUTPUT} for an FMU, output for --data)")
    p.add_argument("--plant-param", action="append", default=[], metavar="NAME=VALUE",
                   help="set an FMU parameter before the sweep (repeatable), e.g. coulomb_n=0 on the built-in plant")
    p.add_argument("--amplitude", type=positive_float, default=500e-6, metavar="A",
                   help="peak of the multisine command [input unit, m] (default 500e-6); friction distorts small sweeps")
    p.add_argument("--sample-rate", type=positive_float, default=None, metavar="HZ",
                   help="master step / sample rate [Hz] (default 100e3; --data: from time_s). Sample a plant with "
                        "its own digital loop at that loop's rate")
    p.add_argument("--period-samples", type=int_at_least(1), default=None, metavar="P",
                   help="samples per multisine period (resolution fs / P; the impulse response must decay within "
                        "P samples) (default 8192; --data: the file's header, else 8192)")
    p.add_argument("--periods", type=int_at_least(1), default=16, metavar="K", help="measured periods, the averages (default 16)")
    p.add_argument("--settle-periods", type=int_at_least(0), default=None, metavar="S",
                   help="periods applied before measuring (default 1; --data: the file's header, else 1)")
    p.add_argument("--phases", choices=("schroeder", "random"), default="schroeder", help="multisine phases (default schroeder)")
    p.add_argument("--band", metavar="LOW:HIGH", default=None,
                   help="band [Hz] where the fit is judged and reported (the excitation always covers 0 to fs/2, "
                        "which ERA needs); default all excited frequencies")
    p.add_argument("--order", type=int_at_least(1), default=None, metavar="N",
                   help="model order (default: the order the Hankel singular values suggest, printed)")
    p.add_argument("--relative-degree", type=int_at_least(0), default=1, metavar="R",
                   help="poles minus zeros of the model (default 1, the paper's; a rigid body under PD: 2)")
    p.add_argument("--hankel", type=int_at_least(1), default=None, metavar="ROWS",
                   help=f"Hankel rows = columns (default min({HANKEL_SIZE}, (P - 1) // 2))")
    p.add_argument("--min-coherence", type=float, default=0.9, metavar="GAMMA2",
                   help="bins below it are left out of the fit report (default 0.9)")
    p.add_argument("--bootstrap", type=int_at_least(0), default=20, metavar="N",
                   help="bootstrap replicates for the zero confidence (default 20; 0: off)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap and of --phases random (default 0)")
    p.add_argument("--step", type=positive_float, default=27e-6, metavar="M",
                   help="step height for Fig. 4 [input unit, m] (default 27e-6, the paper's)")
    p.add_argument("--step-duration", type=positive_float, default=3e-3, metavar="S", help="Fig. 4 duration [s] (default 3e-3)")
    p.add_argument("--compare", metavar="FILE|paper", default=None,
                   help="also draw this model in both figures ('paper': Table I)")
    p.add_argument("--output-limit", type=float, default=None, metavar="M",
                   help="stop the sweep when |output| exceeds this (default 1e4 x amplitude; 0: off)")
    p.add_argument("--name", default=None, help="model name in the file (default: the file's stem)")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FILE),))


def run(args) -> int:
    from ..identification import IdentifyOptions, run_identification

    progress = Progress(quiet=args.quiet)
    written = run_identification(IdentifyOptions.from_namespace(args), progress=progress)
    for path in written.values():
        progress(f"wrote {path}")
    return 0
