"""The paper's study reproduced: Sections II and III, beyond them the LP optimum and the update laws.

Only ``ffc reproduce`` imports this package. :func:`compute` runs everything
and returns a :class:`Study` (``results.json``'s content and the signals the
figures need); :func:`run` computes it and writes the figures, ``report.md``,
``results.json`` and ``Stage.mo``, which land together (:class:`ffc.outdir.StagedOutput`).
It keeps both cores busy: the LPs (the other sample rate's, the band bounds, the
learning comparison's reference LP) on a worker of their own (or, by default,
the one below), the carry-over and then the figures of Sections II and III on
another, while this process verifies the LPs' commands and computes the rest;
both draw the last figures (docs/design/architecture.md, "Using both cores").

* :mod:`.section2`: every registered feedforward design on the model (the paper's Section II).
* :mod:`.section3`: gradient ILC on the built-in stage, the paper's two runs (Section III).
* :mod:`.optimal`: the minimum settling time of the problem as posed (beyond the paper).
* :mod:`.learning_comparison`: learning toward that optimum, the update laws on mismatched stages.
* :mod:`.carry_over`: a corrective filter learned on one move, applied to unseen moves (issue 19).
* :mod:`.adaptation`: that filter adapted within each move by a filtered-reference LMS (Section IV's proposal).
* :mod:`.figures` and :mod:`.report`: the figures and all the report's text.
"""

from __future__ import annotations

import datetime as _dt
import json
from concurrent.futures import Future
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

import scipy.signal  # noqa: F401  (both processes filter: imported once, before the worker forks, not in each)

from ffcore import DiscreteModel, ModelData, designs
from ffcore.atomic import write_text_atomic
from ffcore.ilc import safe_step
from ffcore.model import ContinuousModel
from ffcore.plant import PhysicalPlant, PlantParams
from ffcore.spec import A_MAX_M_S2, PAPER_PRINTED_A_MAX_M_S2, Spec

from .. import plots
from ..optimum import search_lps
from ..outdir import StagedOutput
from ..parallel import Background
from . import adaptation, carry_over, figures, learning_comparison, optimal, report, section2, section3

__all__ = ["Study", "compute", "run"]


@dataclass(frozen=True, eq=False)
class Study:
    """Everything ``ffc reproduce`` computed (SI units), before anything is written."""

    results: dict                       # results.json without its "run" entry
    data: ModelData
    params: PlantParams
    model_file: str | None
    s2: section2.Section2
    s2_alt: section2.Section2           # Section II at the other a_max (the paper's printed one, or 300 g)
    optimal: optimal.OptimalSection
    runs: dict
    comparison: learning_comparison.Comparison | None
    carried: carry_over.CarryOver       # the carry-over's records (its figure)
    early: list = ()                    # (job, Future) of figures queued on the other core (see compute's `stage`)


def compute(spec: Spec, data: ModelData, cont: ContinuousModel, dmodel: DiscreteModel, params: PlantParams, *,
            iterations: int, model_file: str | None = None, progress=print, background: Background | None = None,
            stage: StagedOutput | None = None, bounds: tuple | None = None, search=None,
            lps: Background | None = None) -> Study:
    """Run the whole study on the model and the built-in stage with `params`.

    With `background` (an entered :class:`ffc.parallel.Background`), the carry-over is computed there (else in
    a Background of its own); with `stage` too, the figures of Sections II and III are drawn there as soon as
    their data exist, into `stage` (the Study's ``early`` jobs and futures). The LPs (the second sample rate's,
    the reference LP's, the band bounds) are solved in `lps` (default: `background`) and verified here.
    `bounds` and `search`: the band bounds and the spec rate's LPs already on their way
    (:func:`ffc.optimum.start_band_bounds`, :func:`ffc.optimum.search_spec_rate`: ``ffc reproduce`` starts them
    before its imports, in the worker it then passes as `lps`); else the bounds are solved in `lps`, the LPs here.
    """
    early = []
    with Background() if background is None else nullcontext(background) as bg:
        lp = bg if lps is None else lps
        # the LPs on the other core (the worker forked during the imports, which has solved the spec rate's and
        # the band bounds meanwhile): y*'s LP first, with this rate's optimum as its guess (the narrower band
        # settles no earlier), then the other rate's. The carry-over, which needs nothing computed here, goes to
        # the main worker, and the figures of Sections II and III behind it as their data exist
        pending = optimal.start(spec, cont, lp, progress=progress, bounds=bounds, search=search,
                                first=lambda r: lp.submit(search_lps, dmodel, learning_comparison.reference_spec(spec),
                                                          guess_s=r.settle_s if r.feasible else None))
        reference = pending.first
        pending.bounds()   # behind them unless on their way: nothing waits for them before the end
        progress("carry-over: a corrective filter learned on one move, applied to unseen moves"
                 + (" (on the other core)" if bg.enabled else ""))
        carrying = bg.submit(_collected, carry_over.run, spec, data, cont, params)
        s2 = section2.run(spec, cont, dmodel, progress=progress)
        alt_a = PAPER_PRINTED_A_MAX_M_S2 if abs(spec.a_max_m_s2 - PAPER_PRINTED_A_MAX_M_S2) > 1e-9 else A_MAX_M_S2
        progress(f"section II again at a_max = {alt_a:g} m/s^2 for the comparison with the paper")
        s2_alt = section2.run(replace(spec, a_max_m_s2=alt_a), cont, dmodel, progress=lambda _m: None,
                              methods=designs.names())
        runs = section3.run(spec, data, PhysicalPlant(cont, params), iterations=iterations, progress=progress)
        if stage is not None:
            early = _queue(bg, figures.section2(s2, stage) + figures.section3(runs, spec, stage))
        progress("adaptation within a move: the filtered-reference LMS")
        adapted = adaptation.run(spec, data, cont, params, progress=progress)
        comparison, rows, setup = learning_comparison.for_reproduce(spec, cont, dmodel, params,
                                                                    optimal=pending.result,
                                                                    reference=lambda: reference.result().result(),
                                                                    progress=progress)
        carried, lines = carrying.result()
        for line in lines:
            progress(line)
        opt = pending.section()
    results = {
        **section2.results(s2, s2_alt),
        "optimal": opt.entry(),
        "plant": params.to_json(),
        "learning_comparison": rows,
        "learning_comparison_setup": setup,
        "carry_over": carried.to_json(),
        "adaptation": adapted.to_json(),
        "ilc": section3.run_json(runs, safe_step(dmodel)),
        "model": {"name": data.name, "file": model_file, "dc_gain": data.dc_gain,
                  "discrete_zeros": int(dmodel.zeros.size), "unstable_discrete_zeros": int(dmodel.unstable_zeros().size)},
        "details": {"optimal": opt.details(), "hinf": s2.designs["hinf"].info,
                    "hinf_fw_settle_s": s2.extra["hinf_fw"].settling.time_s,
                    "hinf_fw_preview_s": s2.designs["hinf_fw"].preview_s,
                    "hinf_shift_s": s2.extra["hinf_shift_s"]},
    }
    return Study(results=results, data=data, params=params, model_file=model_file, s2=s2, s2_alt=s2_alt,
                 optimal=opt, runs=runs, comparison=comparison, carried=carried, early=early)


def _collected(fn, *args):
    """``fn(*args, progress=...)`` and the progress lines it printed, kept to be printed by the caller (a worker's
    lines would interleave with this process's)."""
    lines: list[str] = []
    return fn(*args, progress=lines.append), lines


def _queue(background: Background, jobs: list) -> list:
    """Each figure job as its own task on the other core (drawn at once here where there is none)."""
    return [(job, background.submit(plots.draw, [job])) for job in jobs]


def _drain(queued: list) -> list[Path]:
    """Wait for the queued figures, drawing here, from the back of the queue, those the other core has not
    begun: both cores draw until the queue is empty. Their paths, in the queue's order."""
    results = [future for _job, future in queued]
    for i in range(len(queued) - 1, -1, -1):
        job, future = queued[i]
        if not future.cancel():    # running or done: so is everything before it (the worker takes them in order)
            break
        results[i] = _done(plots.draw([job]))
    return [p for f in results for p in f.result()]


def _done(value) -> Future:
    f: Future = Future()
    f.set_result(value)
    return f


def _write(study: Study, stage: StagedOutput, *, progress, background: Background) -> list[str]:
    """Figures, ``results.json``, ``report.md`` and ``Stage.mo`` into `stage`; the figure paths."""
    from ..modelica import export_package

    progress("drawing figures")
    # Sections II and III are queued on the other core (compute's): the rest queued behind them
    opt = figures.optimal(study.optimal, study.s2, stage)
    carried = figures.carry_over(study.carried, stage)
    queued = list(study.early) + _queue(background, opt + carried)
    last = figures.learning_comparison(study.comparison, stage) if study.comparison is not None else []
    drawn = plots.draw(last)                       # the most expensive figure here first
    n2, n3 = len(figures.section2(study.s2, stage)), len(study.early)
    got = _drain(queued)                           # Sections II, III, then the optimum and the carry-over
    paths = got[:n2] + got[n3:n3 + len(opt)] + got[n2:n3] + got[n3 + len(opt):] + drawn   # the report's order
    figs = [str(Path(p).relative_to(stage.path)) for p in paths]
    results = {**study.results, "run": {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                                        "elapsed_s": round(progress.elapsed, 2)}}
    write_text_atomic(stage.file("results.json"), json.dumps(results, indent=2) + "\n")
    write_text_atomic(stage.file("report.md"), report.render(results, study.runs, figs))
    write_text_atomic(stage.file("Stage.mo"), export_package(study.data, study.params,
                                                             source_file=study.model_file))
    return figs


def run(spec: Spec, data: ModelData, cont: ContinuousModel, dmodel: DiscreteModel, params: PlantParams, *,
        iterations: int, out, model_file: str | None = None, progress=print, bounds: tuple | None = None,
        search=None, lps: Background | None = None) -> list[str]:
    """:func:`compute`, then the figures, ``results.json``, ``report.md`` and ``Stage.mo`` into `out`, with
    both cores busy throughout; the figure paths. `bounds`, `search`, `lps`: as :func:`compute`'s.

    The output folder is checked first; the files land together when everything is done, and a failure
    (or an interrupt) leaves nothing in it: the other core's worker is stopped before the staging
    folder is removed.
    """
    with StagedOutput(out) as stage, Background() as bg:   # on a failure the worker stops before the stage goes
        study = compute(spec, data, cont, dmodel, params, iterations=iterations, model_file=model_file,
                        progress=progress, background=bg, stage=stage, bounds=bounds, search=search, lps=lps)
        return _write(study, stage, progress=progress, background=bg)
