"""``ffc reproduce``: the paper's study on the built-in default, as a report (:mod:`ffc.reproduce`).

Writes ``DIR/report.md``, ``DIR/figures/*.png``, ``DIR/results.json`` and
``DIR/Stage.mo``. They are staged while the study runs and land together when
everything is done; a failure leaves nothing (see :mod:`ffc.outdir`).
"""

from __future__ import annotations

import gc

from ffcore.spec import ILC_ITERATIONS

from ..common import (
    add_model_options,
    add_option,
    add_plant_options,
    add_quiet_option,
    add_spec_options,
    int_at_least,
    load_discrete,
    plant_params_from_args,
    spec_from_args,
)
from ..outdir import FOLDER
from ..progress import Progress

#: allocations between two collections of the garbage collector's youngest generation during the study (Python: 700)
GC_YOUNG_THRESHOLD = 20_000


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's results on a model (default: the paper's stage)",
                       description="Run Sections II and III of Wen & Potsaid on the model and write report.md, "
                                   "figures/*.png and results.json into --out.")
    add_model_options(p)
    add_spec_options(p)
    add_plant_options(p)
    add_option(p, "--iterations", type=int_at_least(1), default=ILC_ITERATIONS)  # per Section III run
    p.add_argument("--out", metavar="DIR", default="report", help="output folder (default ./report)")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FOLDER),))


def run(args) -> int:
    progress = Progress(quiet=args.quiet)
    spec = spec_from_args(args)
    params = plant_params_from_args(args)
    # The spec rate's LPs and the band bounds need scipy.optimize alone: a worker forked now solves them on
    # the other core while this one imports the rest (scipy.signal, matplotlib: about 2 s), which would
    # otherwise leave it idle; the LPs' command is verified here (it is filtered: scipy.signal). The study's
    # other LPs (the reference LP, the other rate's) follow there; ffc.reproduce's own worker forks after
    # those imports (both processes use them) and takes the carry-over and figures.
    # The modules are long-lived: frozen out of the garbage collector's generations before each fork, its full
    # collections no longer walk numpy's, scipy's and matplotlib's objects (one took 0.47 s while the figures were
    # drawn, at load 4) in this process nor in the workers, which would also copy the pages they touch; and the
    # youngest generation is collected every GC_YOUNG_THRESHOLD allocations instead of 700, so that fewer young
    # objects reach the older generations (this process's collections: 1.2 s at load 4 as Python sets them, 0.73 s
    # frozen, 0.35 s frozen with this threshold). Both are undone when the command returns.
    from ..optimum import search_spec_rate, start_band_bounds
    from ..parallel import Background

    threshold = gc.get_threshold()
    gc.freeze()
    gc.set_threshold(GC_YOUNG_THRESHOLD, *threshold[1:])
    try:
        with Background() as early:
            search = early.submit(search_spec_rate, args.model, spec)
            bounds = start_band_bounds(spec, early)
            from .. import reproduce

            progress(f"model {args.model or 'paper (Table I)'}, ZOH at {spec.sample_rate_hz / 1e3:g} kHz")
            data, cont, dmodel = load_discrete(args.model, spec.sample_rate_hz)
            gc.freeze()
            figs = reproduce.run(spec, data, cont, dmodel, params, iterations=args.iterations, out=args.out,
                                 model_file=args.model, progress=progress, bounds=bounds, search=search,
                                 lps=early)
    finally:
        gc.set_threshold(*threshold)
        gc.unfreeze()   # back in the oldest generation (a caller's process, a test's, collects them as before)
    progress(f"wrote {args.out}/report.md, results.json, Stage.mo and {len(figs)} figures in {progress.elapsed:.1f} s")
    return 0
