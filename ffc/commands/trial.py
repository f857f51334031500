"""``ffc trial``: learning on a real stage, one drive record at a time (init, update, status)."""

from __future__ import annotations

from ffcore.spec import BASIS_DEFAULT, CONTROLLER_UPDATE_LAWS, PLANT_OUTPUT, SPEC, TRIAL_BY_NAME, unit_text

from ..common import (
    add_learning_options,
    add_model_options,
    add_profile_options,
    add_quantity,
    add_quiet_option,
    add_spec_options,
    command_lines,
    finite_float,
    learning_weights,
    limits_from_args,
    positive_float,
    spec_from_args,
    warn,
)
from ..outdir import FOLDER
from ..progress import Progress


def register(sub) -> None:
    p = sub.add_parser("trial", help="learning on a real stage from the drive's records (init, update, status)",
                       description="Close the learning loop through a real drive: `ffc trial init` writes the first "
                                   "command table; play it on the stage, log the encoder, and `ffc trial update` "
                                   "aligns the drive's record to the command (its rate, start, delay, offset and "
                                   "counts), learns, and writes the next command. Every file is written whole or "
                                   "not at all; state.json is the commit point.")
    tsub = p.add_subparsers(dest="trial_command", metavar="STEP", required=True)

    i = tsub.add_parser("init", help="start a campaign: state.json and command_000.csv",
                        description="Design the initial command and write DIR/state.json (ffcore.learning/1, the "
                                    "state the controller FMU uses) and DIR/command_000.csv (time_s,command_m).")
    add_model_options(i)
    add_spec_options(i)
    add_profile_options(i)
    add_learning_options(i, laws=CONTROLLER_UPDATE_LAWS)
    add_quantity(i, TRIAL_BY_NAME["tail_s"], dest="tail_s")
    add_quantity(i, TRIAL_BY_NAME["hold_after_rest_s"], dest="hold_after_rest_s")
    i.add_argument("--out", required=True, metavar="DIR", help="the trial folder")
    i.set_defaults(func=run_init, outputs=(("out", FOLDER),))

    u = tsub.add_parser("update", help="learn from the record of the command just played; write the next one",
                        description="Read the drive's record of DIR/command_k.csv, align it to the command grid "
                                    "(delay and offset estimated against the model's prediction), update the command "
                                    "and write command_{k+1}.csv, the trial's figures and a row of trials.csv.")
    u.add_argument("folder", metavar="DIR", help="the trial folder")
    u.add_argument("--measured", required=True, metavar="FILE.csv", help="the drive's record of the last command")
    u.add_argument("--time-column", default="time_s", metavar="NAME", help="time column [s] (default time_s)")
    u.add_argument("--position-column", default=PLANT_OUTPUT, metavar="NAME",
                   help=f"position column (default {PLANT_OUTPUT}); counts with --position-scale")
    u.add_argument("--position-scale", type=finite_float, default=1.0, metavar="S",
                   help="metres per unit of the position column, e.g. 1e-8 for 10 nm counts (default 1)")
    u.add_argument("--position-offset", type=finite_float, default=0.0, metavar="X",
                   help="added after the scale [m] (default 0; a constant offset left is estimated anyway)")
    u.add_argument("--max-delay", type=positive_float, default=1e-3, metavar="S",
                   help="the record's delay is searched within +-S seconds (default 1e-3)")
    g = u.add_argument_group("checks: when given, these must match the campaign's")
    add_model_options(g)
    for q in SPEC:
        g.add_argument(q.flag, dest=f"check_{q.name}", type=finite_float if q.name == "length_m" else positive_float,
                       default=None, metavar=q.metavar,
                       help=f"{q.description} [{unit_text(q.unit)}] the campaign was started with (a check)")
    add_quiet_option(u)
    u.set_defaults(func=run_update)

    st = tsub.add_parser("status", help="what the trial folder holds and what to do next (repairs derived files)")
    st.add_argument("folder", metavar="DIR")
    st.set_defaults(func=run_status)


def _config(args):
    from ffcore.modelfile import load_model
    from ffcore.session import SessionConfig

    spec = spec_from_args(args)
    limits = limits_from_args(args)
    weight, basis_weight = learning_weights(args)
    reference = args.reference or ("shifted" if args.initial == "zero" else "model")
    return SessionConfig(model=load_model(args.model), profile_kind=args.profile, length_m=spec.length_m,
                         v_max_m_s=spec.v_max_m_s, a_max_m_s2=spec.a_max_m_s2,
                         j_max_m_s3=args.j_max if args.profile == "scurve" else None, epsilon_m=spec.epsilon_m,
                         initial=args.initial, reference=reference, reference_shift=args.reference_shift,
                         alpha=args.alpha, sample_rate_hz=spec.sample_rate_hz, tail_s=args.tail_s,
                         hold_after_rest_s=args.hold_after_rest_s, update_law=args.method, weight=weight,
                         basis=",".join(args.basis or BASIS_DEFAULT), basis_taps=args.taps, basis_preview=args.preview,
                         basis_estimator=args.estimator, basis_weight=basis_weight,
                         u_max_m=limits.u_max_m, du_max_m_s=limits.du_max_m_s, d2u_max_m_s2=limits.d2u_max_m_s2,
                         limits=limits.mode, final_value=args.final_value)


def run_init(args) -> int:
    from ffcore.limits import command_peaks

    from ..trial import command_path, init_campaign

    config, start = _config(args), None
    if args.filter:
        from ffcore.basis_ilc import BasisFilter

        start = BasisFilter.load(args.filter)
    camp, warnings = init_campaign(args.out, config, start_filter=start)
    s = camp.session
    st = s.config
    print(f"campaign     {args.out}: {st.length_m * 1e6:g} um move within +-{st.epsilon_m * 1e6:g} um, "
          f"{st.initial} initial command, {st.update_law} updates, model {args.model or 'paper (Table I)'}")
    print(f"command      {command_path(camp.folder, 0)} ({s.samples} samples at {st.sample_rate_hz / 1e3:g} kHz, "
          f"{s.samples * s.dt * 1e3:.4g} ms; time_s,command_m)")
    for line in command_lines(command_peaks(s.command, s.dt), st.drive_limits):
        print(line)
    for w in warnings:
        warn("trial", w)
    print("next         play the command on the drive (one position command per sample, then hold its last value), "
          "log the encoder, and run")
    print(f"             ffc trial update {args.out} --measured RECORD.csv [--time-column NAME --position-column NAME "
          "--position-scale S --position-offset X]")
    return 0


def run_update(args) -> int:
    from ffcore.modelfile import load_model
    from ffcore.session import model_hash

    from ..trial import command_path, open_campaign, update_campaign

    progress = Progress(quiet=args.quiet)
    expect = {q.name: getattr(args, f"check_{q.name}") for q in SPEC if getattr(args, f"check_{q.name}") is not None}
    if args.model is not None:
        expect["model"] = model_hash(load_model(args.model))
    camp = open_campaign(args.folder, expect=expect)
    k = camp.session.trial
    progress(f"trial {k}: aligning {args.measured} to {command_path(camp.folder, k).name}")
    res = update_campaign(camp, args.measured, time_column=args.time_column, position_column=args.position_column,
                          scale=args.position_scale, offset=args.position_offset, max_delay_s=args.max_delay,
                          figures=trial_figures)
    r, al, s = res.row, res.alignment, camp.session
    st = "not settled" if r["settle_s"] is None else f"{r['settle_s'] * 1e3:.3f} ms"
    print(f"record       {al.record_rate_hz / 1e3:.6g} kHz, delay {al.delay_s * 1e6:.3f} us "
          f"({al.delay_s / s.dt:.3f} command samples), offset {al.offset_m * 1e6:.6g} um, residual rms "
          f"{al.residual_rms_m * 1e9:.3g} nm against the model")
    print(f"trial {k:<6} settle {st}, holds {'yes' if r['holds'] else 'no'}, max |y - y*| "
          f"{r['max_abs_error_m'] * 1e6:.4g} um, rms {r['rms_error_m'] * 1e6:.4g} um")
    if not r["holds"] and s.last_update.hold.reason:
        print(f"             {s.last_update.hold.reason}")
    for line in command_lines(s.last_update.peaks, s.config.drive_limits):
        print(line)
    for w in res.warnings:
        warn("trial", w)
    print(f"next         play {command_path(camp.folder, res.next_trial)} (figures: "
          f"{', '.join(res.figures) or 'none'})")
    if res.diverging:
        print(f"ffc trial: {res.diverging}", file=__import__("sys").stderr)
        return 1
    return 0


def run_status(args) -> int:
    from ..trial import campaign_status, open_campaign

    for line in campaign_status(open_campaign(args.folder)):
        print(line)
    return 0


def trial_figures(camp, k: int, al, played, hold) -> list[str]:
    """Trial k's figures: the command (played and next), the output against y*, the error with the band."""
    import numpy as np

    from ffcore.metrics import first_applied

    from .. import plots

    s = camp.session
    um, ms = 1e6, 1e3
    eps = s.config.epsilon_m
    n = al.output.size
    t = np.arange(n) * s.dt * ms
    ref = np.concatenate([s.reference, np.full(max(0, n - s.samples), s.reference[-1])])[:n]
    tc = np.arange(s.samples) * s.dt * ms
    summary = s.history[-1]
    window = (0.0, min(t[-1], max(3.0 * s.profile.duration_s * ms, (summary.settle_s or 0) * ms * 1.5, 2.0)))
    fig = camp.folder / "figures"
    start = first_applied(played) * s.dt   # settling is counted from the first applied sample (ffcore.metrics)
    marks = [] if summary.settle_s is None else [((start + summary.settle_s) * ms,
                                                  f"settled {summary.settle_s * ms:.3f} ms"
                                                  + ("" if summary.holds else ", does not hold"))]
    paths = [
        plots.time_series(fig / f"trial_{k:03d}_command.png",
                          [[plots.Line(tc, played * um, f"command {k} (played)"),
                            plots.Line(tc, s.command * um, f"command {k + 1} (next)", "--")]],
                          title=f"Trial {k}: command", ylabels=["command [um]"], xlim=window),
        plots.time_series(fig / f"trial_{k:03d}_output.png",
                          [[plots.Line(t, ref * um, "reference y*", "--"), plots.Line(t, al.output * um, "measured y")]],
                          title=f"Trial {k}: output against y* (delay {al.delay_s * 1e6:.2f} us, offset "
                                f"{al.offset_m * 1e6:.4g} um removed)", ylabels=["position [um]"], xlim=window),
        plots.time_series(fig / f"trial_{k:03d}_error.png",
                          [[plots.Line(t, (al.output - s.config.length_m) * um, "y - target"),
                            plots.Line(t, (al.output - ref) * um, "y - y*", ":")]],
                          title=f"Trial {k}: error and the +-{eps * um:g} um band", ylabels=["error [um]"],
                          band=(0.0, eps * um), marks=marks, xlim=(0.0, t[-1]), ylim=(-10 * eps * um, 10 * eps * um)),
    ]
    return [str(p.relative_to(camp.folder)) for p in paths]

