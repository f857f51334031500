"""``ffc reproduce``: the paper's study on the built-in default, as a report.

Writes ``DIR/report.md``, ``DIR/figures/*.png`` and ``DIR/results.json``.
Everything is computed before anything is written; the files then land
together (see :mod:`ffc.outdir`).
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import replace

from ffcore.spec import A_MAX_M_S2, ILC_ITERATIONS, PAPER_PRINTED_A_MAX_M_S2

from ..common import (
    add_model_options,
    add_plant_options,
    add_quiet_option,
    add_spec_options,
    int_at_least,
    load_discrete,
    plant_params_from_args,
    spec_from_args,
)
from ..outdir import StagedOutput, check_writable
from ..progress import Progress


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's results on a model (default: the paper's stage)",
                       description="Run Sections II and III of Wen & Potsaid on the model and write report.md, "
                                   "figures/*.png and results.json into --out.")
    add_model_options(p)
    add_spec_options(p)
    add_plant_options(p)
    p.add_argument("--iterations", type=int_at_least(1), default=ILC_ITERATIONS,
                   help=f"ILC iterations per Section III run (default {ILC_ITERATIONS})")
    p.add_argument("--out", metavar="DIR", default="report", help="output folder (default ./report)")
    add_quiet_option(p)
    p.set_defaults(func=run)


def section2_results(s2, s2_alt) -> dict:
    """``results.json``'s spec, kinematic, feedforward and comparison_a_max blocks (Section II at both a_max)."""
    return {
        "spec": s2.spec.to_json(),
        "kinematic": s2.kinematic_json(),
        "feedforward": s2.feedforward_json(),
        "comparison_a_max": {
            "a_max_m_s2": s2_alt.spec.a_max_m_s2,
            "kinematic": s2_alt.kinematic_json(),
            "feedforward": {m: {"settle_s": v["settle_s"]} for m, v in s2_alt.feedforward_json().items()},
        },
    }


def run(args) -> int:
    from ffcore import designs
    from ffcore.atomic import write_text_atomic
    from ffcore.ilc import safe_step
    from ffcore.plant import PhysicalPlant

    from .. import learning_comparison, report, section2, section3, section_optimal
    from ..modelica import export_package

    progress = Progress(quiet=args.quiet)
    spec = spec_from_args(args)
    params = plant_params_from_args(args)
    check_writable(args.out)  # fail before computing, not after
    progress(f"model {args.model or 'paper (Table I)'}, ZOH at {spec.sample_rate_hz / 1e3:g} kHz")
    data, cont, dmodel = load_discrete(args.model, spec.sample_rate_hz)

    s2 = section2.run(spec, cont, dmodel, progress=progress)
    alt_a = PAPER_PRINTED_A_MAX_M_S2 if abs(spec.a_max_m_s2 - PAPER_PRINTED_A_MAX_M_S2) > 1e-9 else A_MAX_M_S2
    progress(f"section II again at a_max = {alt_a:g} m/s^2 for the comparison with the paper")
    s2_alt = section2.run(replace(spec, a_max_m_s2=alt_a), cont, dmodel, progress=lambda _m: None,
                          methods=designs.names())

    opt = section_optimal.run(spec, cont, progress=progress)
    plant = PhysicalPlant(cont, params)
    runs = section3.run(spec, data, plant, iterations=args.iterations, progress=progress)
    # learning toward the LP optimum, update laws compared (ffc/learning_comparison.py)
    comparison, comparison_rows, comparison_setup = learning_comparison.for_reproduce(
        spec, cont, dmodel, params, optimal=opt.result, progress=progress)

    results = {
        **section2_results(s2, s2_alt),
        "optimal": opt.entry(),
        "plant": params.to_json(),
        "learning_comparison": comparison_rows,
        "learning_comparison_setup": comparison_setup,
        "ilc": section3.run_json(runs, safe_step(dmodel)),
        "model": {"name": data.name, "file": args.model, "dc_gain": data.dc_gain,
                  "discrete_zeros": int(dmodel.zeros.size), "unstable_discrete_zeros": int(dmodel.unstable_zeros().size)},
        "details": {"optimal": opt.details(), "hinf": s2.designs["hinf"].info,
                    "hinf_fw_settle_s": s2.extra["hinf_fw"].settling.time_s,
                    "hinf_fw_preview_s": s2.designs["hinf_fw"].preview_s,
                    "hinf_shift_s": s2.extra["hinf_shift_s"]},
    }

    with StagedOutput(args.out) as stage:
        progress("drawing figures")
        figs = section2.figures(s2, stage) + section_optimal.figures(opt, s2, stage) + section3.figures(runs, spec, stage)
        if comparison is not None:
            figs += learning_comparison.figure(comparison, stage, spec)
        results["run"] = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                          "elapsed_s": round(progress.elapsed, 2)}
        write_text_atomic(stage.file("results.json"), json.dumps(results, indent=2) + "\n")
        write_text_atomic(stage.file("report.md"), report.render(results, s2, s2_alt, runs, figs))
        write_text_atomic(stage.file("Stage.mo"), export_package(data, params, source_file=args.model))
    progress(f"wrote {args.out}/report.md, results.json, Stage.mo and {len(figs)} figures in {progress.elapsed:.1f} s")
    return 0
