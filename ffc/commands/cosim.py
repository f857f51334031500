"""``ffc cosim``: learning trials by co-simulation of a plant FMU and the controller FMU."""

from __future__ import annotations

import math
from pathlib import Path

from ffcore.spec import CONTROLLER_ERROR, PLANT_INPUT, PLANT_OUTPUT

from ..common import (
    add_limit_options,
    add_loop_options,
    add_quiet_option,
    int_at_least,
    parse_assignments,
    positive_float,
    warn,
)
from ..outdir import StagedOutput, check_writable
from ..progress import Progress


def register(sub) -> None:
    p = sub.add_parser("cosim", help="learning trials: a plant FMU against the ILC controller FMU",
                       description="Co-simulate a plant FMU (ffcore's StagePlant, its native build, or any vendor "
                                   "servo FMU with one real input and one real output, FMI 2.0 or 3.0) with the "
                                   "ILCController FMU, one trial per run, learning from trial to trial.")
    add_loop_options(p)
    p.add_argument("--trials", type=int_at_least(1), default=8, help="number of trials to run (default 8)")
    p.add_argument("--step", type=positive_float, default=None, metavar="S",
                   help="communication step = the controller's sample period [s] (default: the controller's "
                        "sample_period_s, 1e-5)")
    p.add_argument("--stop", type=positive_float, default=None, metavar="T",
                   help="stop time of each run [s] (default: one whole trial, as the controller reports)")
    p.add_argument("--hold", type=positive_float, default=None, metavar="T",
                   help="after each trial, play the final command for T more seconds and check that the output "
                        "stays in the band (the settling time then holds only if it does)")
    add_limit_options(p)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: trial_NNN.csv per trial, summary.csv (a row per trial, every run in the "
                        "folder), figures/, learning_state.json; a folder with a learning state is continued")
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..cosim import CosimSetup, run_trials
    from ..csvio import write_columns

    progress = Progress(quiet=args.quiet)
    out = check_writable(args.out)
    cparams = parse_assignments(args.controller_param, "--controller-param")
    cparams.setdefault("learning_state_file", str(Path(out) / "learning_state.json"))
    from ffcore.spec import LIMITS

    for q in LIMITS:  # the drive's limits are controller parameters (0 = none)
        if getattr(args, q.name) is not None:
            cparams[q.name] = getattr(args, q.name)
    if any(getattr(args, q.name) is not None for q in LIMITS) or args.limits != "refuse":
        cparams["limits"] = args.limits
    setup = CosimSetup.load(args.plant, args.controller, plant_input=args.plant_input, plant_output=args.plant_output,
                            plant_params=parse_assignments(args.plant_param, "--plant-param"),
                            controller_params=cparams, step=args.step, stop=args.stop)
    progress(f"plant {setup.plant.path.name} (FMI {setup.plant.md.fmiVersion}), controller "
             f"{setup.controller.path.name}; learning state {cparams['learning_state_file']}")

    earlier = summary_rows(out)
    rows: list[tuple] = []

    def save_trial(rec):
        write_columns(out / f"trial_{rec.trial:03d}.csv", ["time_s", PLANT_INPUT, PLANT_OUTPUT, CONTROLLER_ERROR],
                      [rec.time, rec.command, rec.position, rec.tracking_error])
        if not rows:      # a run continuing in this folder: the earlier runs' rows first
            rows.extend(earlier[k] for k in sorted(earlier) if k < rec.trial)
        rows.append((rec.trial, math.nan if rec.settle_s is None else rec.settle_s, float(bool(rec.holds)),
                     rec.max_abs_error_m, rec.rms_error_m))
        write_columns(out / SUMMARY, SUMMARY_COLUMNS, list(zip(*rows)))   # every finished trial, a Ctrl-C too

    judge = hold_judge(setup, cparams)
    records = run_trials(setup, args.trials, progress=progress, on_trial=save_trial, hold_s=args.hold or 0.0,
                         judge=judge)
    shown = [*earlier_records(out, rows, records[0].trial), *records]
    with StagedOutput(out) as stage:
        trial_figures(shown, stage)
    missing = sorted(set(range(records[0].trial)) - {int(r[0]) for r in rows})
    if missing:
        warn("cosim", f"{SUMMARY} has no row for the earlier trial(s) {missing} (written before summaries were "
                      f"kept per trial); it covers {len(rows)} of {records[-1].trial + 1} trials")
    progress(f"wrote trials {records[0].trial}..{records[-1].trial}; {SUMMARY} and figures cover {len(rows)} "
             f"trials, to {out}")
    from ffcore.limits import command_peaks, move_warning

    last = records[-1]
    peaks = command_peaks(last.command[:last.trial_samples or None], float(last.time[1] - last.time[0]))
    length = controller_value(setup, cparams, "length_m")
    for w in (move_warning(peaks, length, what=f"the trial {last.trial} command"),
              *(f"trial {r.trial}: the record is too short to tell whether the move holds: {r.hold_note}"
                for r in records[-1:] if r.settle_s is not None and r.holds is False and "need" in r.hold_note)):
        if w:
            warn("cosim", w)
    return 0


SUMMARY = "summary.csv"
SUMMARY_COLUMNS = ["trial", "settle_s", "holds", "max_abs_error_m", "rms_error_m"]


def summary_rows(out: Path) -> dict[int, tuple]:
    """The rows of the summary an earlier run left in `out`, by trial ({} when there is none); a summary written
    before the ``holds`` column gets 0 there."""
    import numpy as np

    from ..csvio import read_columns

    if not (out / SUMMARY).is_file():
        return {}
    c = read_columns(out / SUMMARY, [n for n in SUMMARY_COLUMNS if n != "holds"])
    c.setdefault("holds", np.zeros_like(c["trial"]))
    return {int(row[0]): tuple(float(v) for v in row) for row in zip(*(c[n] for n in SUMMARY_COLUMNS))}


def earlier_records(out: Path, rows: list[tuple], first: int) -> list:
    """The trials before `first` as records for the figures: their trial files with their summary rows."""
    from ..cosim import TrialRecord
    from ..csvio import read_columns

    recs = []
    for trial, settle, holds, max_abs, rms in (r for r in rows if r[0] < first):
        path = out / f"trial_{int(trial):03d}.csv"
        if path.is_file():
            c = read_columns(path, ["time_s", PLANT_INPUT, PLANT_OUTPUT, CONTROLLER_ERROR])
            recs.append(TrialRecord(int(trial), c["time_s"], c[PLANT_INPUT], c[PLANT_OUTPUT], c[CONTROLLER_ERROR],
                                    None if math.isnan(settle) else settle, max_abs, rms, holds=bool(holds)))
    return recs


def controller_value(setup, cparams: dict, name: str) -> float:
    """A real controller parameter as the run sets it: given with --controller-param, else the FMU's start value."""
    from ffcore.spec import CONTROLLER_VARIABLES

    if name in cparams and cparams[name] not in ("", None):
        return float(cparams[name])
    start = {v.name: v.start for v in setup.controller.md.modelVariables}
    if start.get(name) not in (None, ""):
        return float(start[name])
    return float(next(v.start for v in CONTROLLER_VARIABLES if v.name == name))


def hold_judge(setup, cparams: dict):
    """judge(record) -> (holds, note) by :func:`ffcore.holds.hold_check` with the controller's model and move."""
    from ffcore import ContinuousModel, load_model, zoh
    from ffcore.holds import hold_check

    h = float(setup.step or controller_value(setup, cparams, "sample_period_s"))
    model_file = cparams.get("model_file") or None
    dmodel = zoh(ContinuousModel.from_data(load_model(model_file)), 1.0 / h)
    target = controller_value(setup, cparams, "length_m")
    eps = controller_value(setup, cparams, "epsilon_m")

    def judge(rec):
        n = rec.trial_samples or rec.position.size
        hc = hold_check(dmodel, rec.command, rec.position, target=target, epsilon=eps,
                        explicit_hold_samples=max(0, rec.position.size - n))
        return hc.holds and rec.settle_s is not None, hc.reason

    return judge


def trial_figures(records, stage) -> list[str]:
    import numpy as np

    from .. import plots

    um, ms = 1e6, 1e3
    last = records[-1]
    t = last.time * ms
    end = t[-1]
    shown = [r for r in records if r is records[0] or r is last or r.trial % max(1, math.ceil(len(records) / 4)) == 0]
    paths = [
        plots.time_series(stage.file("figures/trials_output.png"),
                          [[plots.Line(r.time * ms, r.position * um, f"trial {r.trial}") for r in shown],
                           [plots.Line(r.time * ms, r.tracking_error * um, f"trial {r.trial}") for r in shown]],
                          title="Co-simulation: plant output per trial", ylabels=["position [um]", "y - y* [um]"],
                          xlim=(0, min(end, 3 * _move_end(last) * ms))),
        plots.time_series(stage.file("figures/trials_command.png"),
                          [[plots.Line(r.time * ms, r.command * um, f"trial {r.trial}") for r in shown]],
                          title="Co-simulation: command per trial", ylabels=["command [um]"],
                          xlim=(0, min(end, 3 * _move_end(last) * ms))),
        plots.semilogy_series(stage.file("figures/convergence.png"),
                              [[plots.Line([r.trial for r in records], [r.max_abs_error_m * um for r in records], "max", "o-"),
                                plots.Line([r.trial for r in records], [r.rms_error_m * um for r in records], "rms", "s--")],
                               [plots.Line([r.trial for r in records],
                                           [np.nan if r.settle_s is None else r.settle_s * ms for r in records], "", "o-")]],
                              title="Co-simulation: error and settling time per trial",
                              ylabels=["y - y* [um]", "settling [ms]"], xlabel="trial", logy=[True, False]),
    ]
    return [str(p.relative_to(stage.path)) for p in paths]


def _move_end(rec) -> float:
    """Time after which the command no longer changes much (for the plot window) [s]."""
    import numpy as np

    du = np.abs(np.diff(rec.command))
    idx = np.flatnonzero(du > 1e-3 * max(du.max(), 1e-300))
    return float(rec.time[idx[-1]]) if idx.size else float(rec.time[-1])
