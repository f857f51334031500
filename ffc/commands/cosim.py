"""``ffc cosim``: learning trials by co-simulation of a plant FMU and the controller FMU."""

from __future__ import annotations

import math
from pathlib import Path

from ffcore.spec import CONTROLLER_ERROR, PLANT_INPUT, PLANT_OUTPUT

from ..common import (
    add_limit_options,
    add_loop_options,
    add_quiet_option,
    command_lines,
    int_at_least,
    parse_assignments,
    positive_float,
    warn,
)
from ..outdir import FOLDER, StagedOutput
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
                   help="output folder: trial_NNN.csv per trial, summary.csv, figures/, learning_state.json")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FOLDER),))


def run(args) -> int:
    from ..cosim import CosimSetup, run_trials
    from ..csvio import write_columns

    progress = Progress(quiet=args.quiet)
    out = Path(args.out)  # checked by ffc.cli before the run (ffc.outdir.claimed)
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

    def save_trial(rec):
        write_columns(out / f"trial_{rec.trial:03d}.csv", ["time_s", PLANT_INPUT, PLANT_OUTPUT, CONTROLLER_ERROR],
                      [rec.time, rec.command, rec.position, rec.tracking_error])

    judge = hold_judge(setup, cparams)
    records = folder_trials(out, run_trials(setup, args.trials, progress=progress, on_trial=save_trial,
                                            hold_s=args.hold or 0.0, judge=judge), judge)
    with StagedOutput(out) as stage:
        nan = float("nan")
        write_columns(stage.file("summary.csv"), ["trial", "settle_s", "holds", "max_abs_error_m", "rms_error_m"],
                      [[r.trial for r in records], [nan if r.settle_s is None else r.settle_s for r in records],
                       [float(bool(r.holds)) for r in records],
                       [r.max_abs_error_m for r in records], [r.rms_error_m for r in records]])
        trial_figures(records, stage)
    progress(f"wrote trial {records[-1].trial}, summary.csv and figures of trials {records[0].trial}-"
             f"{records[-1].trial} to {out}")
    from ffcore.limits import DriveLimits, command_peaks, move_warning

    last = records[-1]
    peaks = command_peaks(last.command[:last.trial_samples or None], float(last.time[1] - last.time[0]))
    limits = DriveLimits(**{q.name: controller_value(setup, cparams, q.name) or None for q in LIMITS})
    for line in command_lines(peaks, limits):   # every command reports its peaks (issue 13 item 3)
        progress(f"trial {last.trial} {line}")
    length = controller_value(setup, cparams, "length_m")
    for w in (move_warning(peaks, length, what=f"the trial {last.trial} command"), *too_short_warnings(records[-1:])):
        if w:
            warn("cosim", w)
    return 0


def too_short_warnings(records) -> list[str]:
    """One line per record that settled but was judged on too short a record to tell whether it holds (the
    judge's structured ``hold_too_short``, from :class:`ffcore.holds.HoldCheck`, not the wording of its note)."""
    return [f"trial {r.trial}: the record is too short to tell whether the move holds: {r.hold_note}"
            for r in records if r.settle_s is not None and r.holds is False and r.hold_too_short]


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
    """judge(record) -> (holds, note, too_short) by :func:`ffcore.holds.hold_check` with the controller's model and
    move; too_short: the record ends before the model's tail has decayed and no explicit hold check was played."""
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
        return hc.holds and rec.settle_s is not None, hc.reason, not (hc.long_enough or hc.explicit)

    return judge


def folder_trials(out: Path, records: list, judge=None) -> list:
    """Every trial of the session in `out`: this run's `records`, and the trials before them read back from
    their trial_NNN.csv (a run continued into the same folder; judged by `judge` as run_trials judges its
    own). The summary and the figures cover them all."""
    from dataclasses import replace

    from ..cosim import TrialRecord
    from ..csvio import read_columns

    mine = {r.trial: r for r in records}
    last = records[-1]
    every = []
    for k in range(last.trial + 1):   # later numbers are not this session's (it has not played them)
        if k in mine:
            every.append(mine[k])
            continue
        path = out / f"trial_{k:03d}.csv"
        if not path.exists():
            continue
        c = read_columns(path, ["time_s", PLANT_INPUT, PLANT_OUTPUT, CONTROLLER_ERROR])
        rec = TrialRecord.from_signals(k, c["time_s"], c[PLANT_INPUT], c[PLANT_OUTPUT], c[CONTROLLER_ERROR],
                                       target_m=last.target_m, epsilon_m=last.epsilon_m,
                                       trial_samples=min(last.trial_samples, c["time_s"].size))
        if judge is not None:
            holds, note, too_short = judge(rec)
            rec = replace(rec, holds=holds, hold_note=note, hold_too_short=too_short)
        every.append(rec)
    return every


def trial_figures(records, stage) -> list[str]:
    import numpy as np

    from ffcore.metrics import first_applied

    from .. import plots
    from ..text import ms as fmt_ms

    um, ms = 1e6, 1e3
    last = records[-1]
    t = last.time * ms
    end = t[-1]
    shown = [r for r in records if r is records[0] or r is last or r.trial % max(1, math.ceil(len(records) / 4)) == 0]
    colors = {r.trial: f"C{i % 10}" for i, r in enumerate(shown)}
    marks = [plots.Settle(None if r.settle_s is None else (first_applied(r.command) * (r.time[1] - r.time[0])
                                                             + r.settle_s) * ms,
                          f"trial {r.trial}" + ("" if r.settle_s is None else f" settles {fmt_ms(r.settle_s)}"),
                          colors[r.trial]) for r in shown]
    settled = [m.t for m in marks if m.t is not None]   # show the settling, else the command's activity
    window = 1.5 * max(settled) if settled else 3 * _move_end(last) * ms
    errors = plots.ErrorPanel([plots.Line(r.time * ms, (r.position - r.target_m) * um, f"trial {r.trial}",
                                          color=colors[r.trial]) for r in shown],
                              epsilon=last.epsilon_m * um, settles=marks)
    paths = [
        plots.time_series(stage.file("figures/trials_output.png"),
                          [[plots.Line(r.time * ms, r.position * um, f"trial {r.trial}", color=colors[r.trial])
                            for r in shown],
                           errors,
                           [plots.Line(r.time * ms, r.tracking_error * um, f"trial {r.trial}", color=colors[r.trial])
                            for r in shown]],
                          title="Co-simulation: plant output per trial",
                          ylabels=["position [um]", "y - y_d [um]", "y - y* [um]"], xlim=(0, min(end, window))),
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
