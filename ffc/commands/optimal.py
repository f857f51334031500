"""``ffc optimal``: the provably minimum settling time of the paper's problem on a model."""

from __future__ import annotations

import json

from ffcore.spec import PLANT_INPUT

from ..common import (
    add_limit_options,
    add_model_options,
    add_quiet_option,
    add_spec_options,
    command_lines,
    limits_from_args,
    load_discrete,
    positive_float,
    spec_from_args,
    warn,
)
from ..progress import Progress
from ..outdir import FILE


def register(sub) -> None:
    p = sub.add_parser("optimal", help="minimum settling time by LP, with the certificate one sample earlier",
                       description="Solve the paper's problem as posed: the command that settles fastest into "
                                   "+-epsilon under the output's velocity and acceleration limits (sparse LP, "
                                   "HiGHS), and the certificate that one sample earlier is infeasible.")
    add_model_options(p)
    add_spec_options(p)
    p.add_argument("--horizon", type=positive_float, default=None, metavar="S",
                   help="horizon by which the state must reach rest [s] (default: kinematic time + 2 ms)")
    add_limit_options(p, modes=False)  # LP constraints: nothing to refuse or project
    p.add_argument("--json", action="store_true", help="print the results.json 'optimal' entry")
    add_quiet_option(p)
    p.add_argument("--out", metavar="FILE.csv", default=None, help="write the command as CSV time_s,command_m")
    p.set_defaults(func=run, outputs=(("out", FILE),))


def bounds(spec) -> dict:
    """The kinematic references: exact stop (the triangle) and band use (double integrator, same LP)."""
    from ..optimum import band_bound_s

    return {"exact_stop_s": spec.profile("trapezoid").duration_s,
            "band_double_integrator_s": band_bound_s(spec, spec.sample_rate_hz)}


def run(args) -> int:
    from ffcore.optimal import minimum_settling

    from ..csvio import write_columns
    from ..optimum import optimal_entry

    spec = spec_from_args(args)
    _, _, dmodel = load_discrete(args.model, spec.sample_rate_hz)
    progress = Progress(quiet=args.quiet)
    limits = limits_from_args(args)
    r = minimum_settling(dmodel, spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s, a_max=spec.a_max_m_s2,
                         horizon_s=args.horizon, u_max=limits.u_max_m, du_max=limits.du_max_m_s,
                         d2u_max=limits.d2u_max_m_s2, progress=progress)
    if not r.feasible:
        if args.json:
            print(json.dumps({"spec": spec.to_json(), "optimal": optimal_entry(r), "message": r.message}, indent=2))
        else:
            print(f"infeasible  {r.message}")
        return 1
    from ffcore.limits import command_peaks, move_warning

    b = bounds(spec)
    peaks = command_peaks(r.command, r.dt)
    warning = move_warning(peaks, spec.length_m, what="the optimal command")
    if args.out:
        write_columns(args.out, ["time_s", PLANT_INPUT], [[k * r.dt for k in range(r.command.size)], r.command])
    if args.json:
        print(json.dumps({"spec": spec.to_json(), "optimal": {**optimal_entry(r), **peaks.to_json()},
                          "limits": limits.to_json(), "bounds": b,
                          "certified_any_input": r.certified_any_input, "message": r.message}, indent=2))
        if warning:
            warn("optimal", warning)
        return 0
    ms = 1e3
    kind = ("for any command length" if r.certified_any_input
            else f"within the {r.horizon_s * ms:.2f} ms horizon")
    print(f"model          {args.model or 'paper (Table I)'} at {spec.sample_rate_hz / 1e3:g} kHz")
    print(f"settling       {r.settle_s * ms:.3f} ms (sample {r.settle_index}), minimum: "
          f"{r.infeasible_below_s * ms:.3f} ms is infeasible {kind} (HiGHS: {r.certificate.message})")
    print(f"bounds         {b['exact_stop_s'] * ms:.4f} ms kinematic exact stop, "
          f"{b['band_double_integrator_s'] * ms:.3f} ms double integrator using the band; the model's "
          f"zeros cost {(r.settle_s - b['band_double_integrator_s']) * 1e6:.0f} us over the latter")
    print("holds          yes (the LP holds the state at the equilibrium of the final command)")
    print(f"peaks          velocity {r.peak_velocity_m_s:.4g} m/s, acceleration {r.peak_accel_m_s2:.4g} m/s^2")
    for line in command_lines(peaks, limits):
        print(f"{line[:12]:<15}{line[12:].strip()}")
    print(f"search         {r.n_lp_solves} LPs in {r.solve_time_s:.2f} s")
    if args.out:
        print(f"command        {args.out}")
    if warning:
        warn("optimal", warning)
    return 0
