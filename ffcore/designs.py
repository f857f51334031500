"""The registry of feedforward designs: one entry per design.

A design is a :class:`DesignMethod`: its filter builder, the options it takes,
how its command is laid on the trial grid, its title, the factual note the
reports print, and what the paper (Section II) says about it. Everything
that offers a choice of design reads this registry by name: ``ffc design``,
``ffc learn --initial``, ``ffc reproduce``'s tables and report, the sweep, the
learning session and the controller FMU's ``design`` parameter. A new design
is one :func:`register` call, in any module:

>>> from ffcore import designs
>>> designs.names()
('noncausal', 'zpetc', 'aci', 'hinf')
>>> designs.get("aci").title
'approximate causal inverse, eq. (5)'

The built-in builders and notes import the numerics (:mod:`ffcore.inverse`,
:mod:`ffcore.hinf`) when they run, so that listing the designs (the command
line's help) loads no numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from .errors import DesignError

__all__ = ["DesignMethod", "DesignFilter", "register", "unregister", "get", "names", "DESIGNS", "trim_leading_zeros",
           "design_note"]


@dataclass(frozen=True, eq=False)
class DesignFilter:
    """What a builder returns: the filter F and its diagnostics.

    Attributes
    ----------
    filter : ffcore.filters.DigitalFilter
        F, applied to y_des.
    info : dict
        Diagnostics stored on :attr:`ffcore.feedforward.Feedforward.info`.
    """

    filter: object
    info: dict


@dataclass(frozen=True, eq=False)
class DesignMethod:
    """One feedforward design.

    Attributes
    ----------
    name : str
        The name on the command line and in ``results.json`` ("aci").
    title : str
        What reports call it ("approximate causal inverse, eq. (5)").
    section : str
        The paper's section ("II-C"), or "" for a design the paper does not have.
    paper_result : str
        What the paper reports for it (the report's "paper" column).
    options : tuple of str
        The option names :func:`ffcore.feedforward.design` accepts for it.
    build : callable
        ``build(model, options) -> DesignFilter``; `options` holds only names of `options`.
    note : callable
        ``note(ff, ev, model) -> str``: what the design achieves and where it falls short
        (a :class:`~ffcore.feedforward.Feedforward`, its :class:`~ffcore.feedforward.Evaluation`).
    command : callable
        ``command(filtered, model, target, epsilon, options) -> (command, preview, info)`` lays
        F y_des (a :class:`~ffcore.filters.FilterOutput`) on the trial grid; default
        :func:`trim_leading_zeros`. Whatever it returns, the command then starts at its
        first applied sample (:func:`ffcore.feedforward.design` trims the rest).
    """

    name: str
    title: str
    section: str
    paper_result: str
    options: tuple[str, ...]
    build: Callable
    note: Callable
    command: Callable | None = None

    def lay_out(self, filtered, model, target: float, epsilon: float, options: dict):
        """The command from its first applied sample, its preview [samples] and extra diagnostics.

        See :attr:`command`; the preview is negative when the first applied sample comes after k = 0.
        """
        if self.command is None:
            command, pre = trim_leading_zeros(filtered.output, filtered.start)
            return command, pre, {}
        command, pre, extra = self.command(filtered, model, target, epsilon, options)
        command, pre = trim_leading_zeros(command, pre)
        return command, pre, extra


#: name -> DesignMethod, in registration order
DESIGNS: dict[str, DesignMethod] = {}


def register(method: DesignMethod) -> DesignMethod:
    """Add `method` to the registry (a name already taken is refused)."""
    if not isinstance(method, DesignMethod):
        raise TypeError(f"register() takes a DesignMethod, got {type(method).__name__}")
    if method.name in DESIGNS or method.name == "zero":
        raise DesignError(f"design {method.name!r} is already registered (or reserved)")
    DESIGNS[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove a design (tests that register one of their own)."""
    DESIGNS.pop(name, None)


def names() -> tuple[str, ...]:
    """The registered designs' names, in registration order."""
    return tuple(DESIGNS)


def get(name: str) -> DesignMethod:
    """The design called `name`, or :class:`~ffcore.errors.DesignError` naming the known ones."""
    try:
        return DESIGNS[name]
    except (KeyError, TypeError):
        raise DesignError(f"method {name!r} is unknown; expected one of {names()}") from None


def design_note(ff, ev, model, *, v_max_m_s: float, a_max_m_s2: float) -> str:
    """A factual sentence or two on what a design achieves and where it falls short.

    The design's own :attr:`DesignMethod.note`, plus what every design shares: not
    settled within the horizon, a horizon too short, the output's peak rates over
    the limits `v_max_m_s` [m/s] and `a_max_m_s2` [m/s^2]. `ff` is a
    :class:`~ffcore.feedforward.Feedforward`, `ev` its
    :class:`~ffcore.feedforward.Evaluation` on `model`.
    """
    parts = []
    st = ev.settling
    if not st.settled:
        parts.append(f"does not settle within the {ff.command.size * ff.dt * 1e3:.1f} ms horizon "
                     f"(final error {st.final_error_m * 1e6:.3g} um)")
    if not st.horizon_ok:
        parts.append("the horizon is shorter than the slowest mode needs to decay below epsilon")
    parts.append(get(ff.method).note(ff, ev, model))
    if ev.peak_accel_m_s2 > a_max_m_s2 * 1.01:
        parts.append(f"output acceleration peaks at {ev.peak_accel_m_s2:.4g} m/s^2 = "
                     f"{ev.peak_accel_m_s2 / a_max_m_s2:.3g} x a_max")
    if ev.peak_velocity_m_s > v_max_m_s * 1.01:
        parts.append(f"output velocity peaks at {ev.peak_velocity_m_s:.4g} m/s = "
                     f"{ev.peak_velocity_m_s / v_max_m_s:.3g} x v_max")
    return "; ".join(parts) + "."


def trim_leading_zeros(u, start: int):
    """Drop the numerically zero samples a command starts with (they are not applied).

    `u[start]` is the sample at k = 0 (the reference's first). Returns the
    command from its first applied sample (:func:`ffcore.metrics.first_applied`)
    and its preview: samples it starts before k = 0, negative when it starts
    after k = 0 (a causal filter whose output at k = 0 is exactly zero).

    >>> import numpy as np
    >>> u, pre = trim_leading_zeros(np.array([0.0, 0.0, 1e-3, 2e-3, 3e-3]), 3)
    >>> u.tolist(), pre
    ([0.001, 0.002, 0.003], 1)
    >>> u, pre = trim_leading_zeros(np.array([0.0, 0.0, 1e-3, 2e-3]), 1)
    >>> u.tolist(), pre
    ([0.001, 0.002], -1)
    """
    from .metrics import first_applied

    first = first_applied(u)
    return u[first:], start - first


# ---------------------------------------------------------------------------- the paper's four designs


def _noncausal_build(model, opts):
    from .inverse import noncausal_filter

    return DesignFilter(noncausal_filter(model, radius=opts.get("radius", 1.0)), {})


def _noncausal_command(filtered, model, target, epsilon, opts):
    from .inverse import best_truncation

    fixed = opts.get("pre")
    if fixed is not None:
        pre = int(fixed)
        if not 0 <= pre <= filtered.start:
            raise DesignError(f"pre = {fixed!r} samples must be in 0..{filtered.start}")
    else:
        pre = best_truncation(filtered.output, filtered.start, model, target, epsilon)
    return filtered.output[filtered.start - pre:], pre, {"full_preview_samples": filtered.start}


def _noncausal_note(ff, ev, model):
    return (f"exact stable inverse (anticausal part backward in time); pre-actuation truncated at "
            f"{ff.preview} samples ({ff.preview_s * 1e6:.0f} us) where the settling time counted from "
            f"the first applied sample is smallest (the full anticausal response spans "
            f"{ff.info['full_preview_samples']} samples); output error after 0: "
            f"{ev.tracking.max_abs_error_m * 1e6:.3g} um max")


def _zpetc_build(model, opts):
    from .inverse import zpetc_filter

    return DesignFilter(zpetc_filter(model, radius=opts.get("radius", 1.0)), {})


def _zpetc_note(ff, ev, model):
    import numpy as np

    f = np.linspace(0, 0.5 / model.dt, 4001)
    gf = np.abs(model.as_filter().then(ff.filter).freqresp(f, model.dt))
    k = int(np.argmax(gf))
    return (f"zero phase but not unity gain: |G F| reaches {gf[k]:.3g} at {f[k] / 1e3:.1f} kHz, so the "
            f"command peaks at {ev.max_abs_command_m:.3g} m for a {abs(ff.target) * 1e6:.0f} um move: "
            f"unusable, as the paper found")


def _aci_build(model, opts):
    from .inverse import aci_filter

    return DesignFilter(aci_filter(model, radius=opts.get("radius", 1.0),
                                   literal_delay=opts.get("literal_delay", False)), {})


def _aci_note(ff, ev, model):
    n_u = model.unstable_zeros().size
    allpass = (f" times an all-pass of the {n_u} unstable zero{'s' if n_u != 1 else ''}" if n_u
               else ": the sampled model is minimum phase")
    return f"unity gain, phase lag (G F = z^-{model.delay}{allpass}); causal, no preview"


def _hinf_build(model, opts):
    from .hinf import model_matching

    variant = opts.get("variant", "F")
    if variant not in ("F", "F/W"):
        raise DesignError(f"hinf variant {variant!r} is unknown; expected 'F' or 'F/W'")
    mm = model_matching(model, **{k: opts[k] for k in ("cutoff_hz", "order", "rho", "suboptimality") if k in opts})
    info = {"variant": variant, "gamma_opt": mm.gamma_opt, "gamma": mm.gamma, "rho": mm.rho,
            "dc_before_correction": mm.dc_before_correction, "dc_at_optimum": mm.dc_at_optimum if math.isfinite(mm.dc_at_optimum) else None,
            "error_hinf": mm.error_hinf,
            "bound": mm.bound, "order": mm.order}
    return DesignFilter(mm.filter if variant == "F" else mm.inverse_target_filter, info)


def _hinf_note(ff, ev, model):
    i = ff.info
    at_opt = "" if i.get("dc_at_optimum") is None else f" ({i['dc_at_optimum']:.3f} at gamma_opt)"
    return (f"gamma_opt {i['gamma_opt']:.3f} (bound max|W(z_i)| = {i['bound']:.3f}), controller at "
            f"gamma {i['gamma']:.3f}, rho {i['rho']:g}; |G F(1)| was {i['dc_before_correction']:.3f} "
            f"before the DC correction{at_opt}; ||G F - W||inf = {i['error_hinf']:.3f} after; the output "
            f"follows W y_des, whose lag a time shift cannot remove when the settling time is "
            f"counted from the first applied sample")


register(DesignMethod(
    name="noncausal", title="non-causal stable inversion", section="II-A",
    paper_result="not pursued: long delay, numerical errors", options=("radius", "pre"),
    build=_noncausal_build, note=_noncausal_note, command=_noncausal_command))
register(DesignMethod(
    name="zpetc", title="ZPETC, eq. (3)", section="II-B", paper_result="not pursued: no unity gain",
    options=("radius",), build=_zpetc_build, note=_zpetc_note))
register(DesignMethod(
    name="aci", title="approximate causal inverse, eq. (5)", section="II-C",
    paper_result="0.86 ms (7.5 % over 0.80)", options=("radius", "literal_delay"),
    build=_aci_build, note=_aci_note))
register(DesignMethod(
    name="hinf", title="H-infinity model matching, eq. (6)-(7)", section="II-D",
    paper_result="0.86 ms (with a time shift)",
    options=("cutoff_hz", "order", "rho", "suboptimality", "variant"), build=_hinf_build, note=_hinf_note))
