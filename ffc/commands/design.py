"""``ffc design``: one profile, one method, any model file."""

from __future__ import annotations

import json

from ffcore.spec import PLANT_INPUT

from ..common import (
    add_design_option,
    add_limit_options,
    add_model_options,
    add_profile_options,
    add_spec_options,
    command_lines,
    limits_from_args,
    load_discrete,
    positive_float,
    spec_from_args,
    warn,
)
from ..text import ms, preview
from ..outdir import FILE


def register(sub) -> None:
    p = sub.add_parser("design", help="design one feedforward command and print its metrics",
                       description="Design the command input of one method for one profile and print the "
                                   "settling time and peak rates on the model.")
    add_model_options(p)
    add_spec_options(p)
    add_profile_options(p)
    add_limit_options(p)
    add_design_option(p, "--method", zero=False, help="feedforward design")
    p.add_argument("--horizon", type=positive_float, default=None, metavar="S",
                   help="time simulated after the move [s] (default: long enough for the slowest mode)")
    p.add_argument("--radius", type=positive_float, default=None,
                   help="zeros with |z| >= RADIUS count as unstable (default 1)")
    p.add_argument("--rho", type=positive_float, default=None, help="hinf: penalty on the command (default 1e-3)")
    p.add_argument("--suboptimality", type=positive_float, default=None,
                   help="hinf: gamma used / optimal gamma (default 1.1)")
    p.add_argument("--variant", choices=("F", "F/W"), default=None, help="hinf: F or F W^-1 (default F)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON (results.json keys)")
    p.add_argument("--out", metavar="FILE.csv", default=None,
                   help="write the command as CSV time_s,command_m (time 0 = first applied sample)")
    p.set_defaults(func=run, outputs=(("out", FILE),))


def method_options(args) -> dict:
    opts = {}
    if args.radius is not None:
        opts["radius"] = args.radius
    for name in ("rho", "suboptimality", "variant"):
        if getattr(args, name) is not None:
            opts[name] = getattr(args, name)
    return opts


def run(args) -> int:
    from ffcore import design, evaluate
    from ffcore.designs import design_note
    from ffcore.holds import hold_check
    from ffcore.limits import command_peaks, move_warning

    from ..csvio import write_columns

    spec = spec_from_args(args)
    limits = limits_from_args(args)
    _, _, dmodel = load_discrete(args.model, spec.sample_rate_hz)
    profile = spec.profile(args.profile, j_max=args.j_max)
    ff = design(args.method, dmodel, profile, epsilon=spec.epsilon_m, horizon_s=args.horizon,
                options=method_options(args), limits=limits)
    ev = evaluate(ff, dmodel, epsilon=spec.epsilon_m)
    peaks = command_peaks(ff.command, ff.dt)
    hold = hold_check(dmodel, ff.command, ev.output, target=ff.target, epsilon=spec.epsilon_m)
    warnings = [*ff.warnings, move_warning(peaks, spec.length_m, what=f"the {args.method} design")]
    if ev.settling.time_s is not None and not hold.holds:
        warnings.append(f"the settling time does not hold: {hold.reason}")
    warnings = [w for w in warnings if w]
    entry = {
        "settle_s": ev.settling.time_s,
        "holds": bool(hold.holds and ev.settling.time_s is not None),
        "preview_s": ff.preview_s,
        **peaks.to_json(),
        "peak_velocity_m_s": ev.peak_velocity_m_s,
        "peak_accel_m_s2": ev.peak_accel_m_s2,
        "limits": limits.to_json(),
        "warnings": warnings,
        "note": design_note(ff, ev, dmodel, v_max_m_s=spec.v_max_m_s, a_max_m_s2=spec.a_max_m_s2),
    }
    if args.out:
        write_columns(args.out, ["time_s", PLANT_INPUT], [(ff.time - ff.time[0]), ff.command])
    if args.json:
        print(json.dumps({"spec": spec.to_json(), "profile": {"kind": profile.kind, "duration_s": profile.duration_s},
                          "feedforward": {args.method: entry}}, indent=2))
    else:
        st = ev.settling
        print(f"model        {args.model or 'paper (Table I)'} at {spec.sample_rate_hz / 1e3:g} kHz")
        print(f"profile      {profile.kind}, {spec.length_m * 1e6:g} um in {profile.duration_s * 1e3:.4f} ms")
        print(f"method       {args.method}")
        print(f"settling     {ms(st.time_s)} "
              f"(band +-{spec.epsilon_m * 1e6:g} um, from the first applied sample)")
        print(f"holds        {'yes' if entry['holds'] else 'no'} ({hold.reason or 'the record outlasts the model tail'})")
        print(f"preview      {preview(ff.preview_s, digits=1)}")
        for line in command_lines(peaks, limits):
            print(line)
        print(f"peak vel.    {ev.peak_velocity_m_s:.4g} m/s (limit {spec.v_max_m_s:g})")
        print(f"peak accel.  {ev.peak_accel_m_s2:.4g} m/s^2 (limit {spec.a_max_m_s2:g})")
        print(f"note         {entry['note']}")
        if args.out:
            print(f"command      {args.out}")
    for w in warnings:
        warn("design", w)
    return 0
