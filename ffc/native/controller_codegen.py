"""Generate ``controller_data.h``, the numbers of the native ILC controller.

Everything comes from one :class:`ffcore.session.LearningSession`, the one the Python controller
builds from the same parameters (:meth:`ffcore.session.SessionConfig.from_fmu_parameters`):

* the model G as its SOS filter (``DiscreteModel.as_filter()``: scipy's sections, gain, delay), and
  as the sparse state space the norm-optimal law's Riccati recursion runs on
  (:func:`ffcore.norm_optimal.lq_realisation`; the C computes the gains at initialization, when the
  weight is known),
* y* and the initial command on the trial grid, the hold-from sample, Algorithm 1's safe step,
* the session's fingerprint as JSON (alpha, update_law and weight are filled in by the C at run
  time, from the parameters it reads then),
* the bytes of the model file (the ``model_file`` parameter is checked against them),
* the variable table.

Doubles are written as exact hexadecimal literals, so the C starts from ffcore's very bits.
:func:`check_realisable` refuses what the C cannot hold, naming the value.
"""

from __future__ import annotations

import json
import math
from string import Template
from typing import Sequence

import numpy as np

import ffcore
from ffcore.basis import BasisSpec, coulomb_name, lowpass_coefficients
from ffcore.holds import final_command
from ffcore.ilc import safe_step
from ffcore.norm_optimal import lq_realisation
from ffcore.session import THETA_RTOL, LearningSession
from ffcore.spec import BASIS_MAX_FUNCTIONS, BASIS_RANK_RTOL

from .codegen import template_text
from .controller_variables import ControllerVariable
from .errors import NativeBuildError

__all__ = ["NATIVE_FINAL_VALUES", "MAX_SAMPLES", "MAX_SECTIONS", "RUNTIME_FINGERPRINT_KEYS", "check_realisable",
           "render_controller_data", "c_string_literal"]

#: longest trial the generator writes (the header holds two doubles per sample)
MAX_SAMPLES = 2_000_000
#: sections the C filter's scratch holds (ILC_MAX_SECTIONS in ilc_core.h)
MAX_SECTIONS = 64
#: the final-value modes the C update implements (ffcore.trial_update): "record" needs the hold check at run time
NATIVE_FINAL_VALUES = ("model", "free")
#: fingerprint entries the C writes from its run-time parameters
RUNTIME_FINGERPRINT_KEYS = ("alpha", "update_law", "weight", "basis", "basis_taps", "basis_preview", "basis_estimator",
                            "basis_weight")


def _hex(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write the non-finite value {x!r} into controller_data.h")
    return x.hex()


def _hex_array(values, per_line: int = 4) -> str:
    items = [_hex(v) for v in np.asarray(values, dtype=float).ravel()]
    return "\n".join("    " + ", ".join(items[i:i + per_line]) + "," for i in range(0, len(items), per_line))


def c_string_literal(text: str, width: int = 100) -> str:
    """`text` (ASCII) as adjacent C string literals of at most `width` characters each."""
    if not text.isascii():
        raise ValueError("c_string_literal needs ASCII text")
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    parts, i = [], 0
    while i < len(escaped):
        j = min(i + width, len(escaped))
        if escaped[j - 1] == "\\" and not escaped[i:j].endswith("\\\\"):  # do not split an escape
            j -= 1
        parts.append(escaped[i:j])
        i = j
    return "\n    ".join(f'"{p}"' for p in parts) or '""'


def check_realisable(session: LearningSession, *, model_label: str) -> None:
    """Refuse a session the C controller cannot hold; the message names the value and the limit.

    Raises
    ------
    NativeBuildError
    """
    g = session.dmodel.as_filter()
    what = f"the native controller cannot realise {model_label}"
    if not g.is_causal:
        raise NativeBuildError(f"{what}: its discrete model is not causal (shift {g.shift}, "
                               f"{g.anti_sos.shape[0]} anticausal sections)")
    if g.sos.shape[0] > MAX_SECTIONS:
        raise NativeBuildError(f"{what}: {g.sos.shape[0]} second-order sections; at most {MAX_SECTIONS} "
                               f"(a model of order <= {2 * MAX_SECTIONS})")
    if g.sos.size and not np.all(g.sos[:, 3] == 1.0):
        raise NativeBuildError(f"{what}: its sections are not normalised (a0 = {g.sos[:, 3].tolist()})")
    for name, values in (("second-order sections", g.sos), ("gain", [g.gain]), ("reference y*", session.reference),
                         ("initial command", session.design_command), ("basis command", session.basis_base)):
        bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float).ravel()))
        if bad.size:
            raise NativeBuildError(f"{what}: its {name} has the non-finite value "
                                   f"{np.asarray(values, dtype=float).ravel()[bad[0]]!r} at index {int(bad[0])}")
    if session.samples > MAX_SAMPLES:
        raise NativeBuildError(f"{what}: a trial of {session.samples} samples; at most {MAX_SAMPLES} "
                               "(shorten tail_s or lower the sample rate)")
    c = session.config
    if "modes" in c.basis_spec().families:
        raise NativeBuildError(f"{what}: basis = {c.basis!r}: the native controller implements the basis families "
                               "derivatives, fir and command-fir, not modes (the Python controller FMU runs it)")
    if c.final_value not in NATIVE_FINAL_VALUES:
        raise NativeBuildError(f"{what}: final_value = {c.final_value!r} needs the hold check on each record, which "
                               f"only the Python controller (ILCController.fmu) runs; expected one of "
                               f"{NATIVE_FINAL_VALUES} for the native controller")
    if c.drive_limits.active:
        raise NativeBuildError(f"{what}: the drive's limits ({c.drive_limits.to_json()}) are enforced by the Python "
                               "controller (ILCController.fmu) only; the native controller takes none")
    if g.shift >= session.samples:
        raise NativeBuildError(f"{what}: its delay of {g.shift} samples is not shorter than the trial "
                               f"({session.samples} samples)")


def _lq_fields(session: LearningSession) -> dict:
    """The template's CTL_LQ_* fields: ffcore.norm_optimal.lq_realisation of the session's model."""
    q = lq_realisation(session.dmodel)
    diag, upper, lower, (rows, cols, values) = q.bands()

    def doubles(x):
        return _hex_array(x) if np.size(x) else "    0.0,"

    return dict(lq_nx=q.states, lq_nx_alloc=max(q.states, 1), lq_band_alloc=max(q.states - 1, 1),
                lq_nnz=rows.size, lq_nnz_alloc=max(rows.size, 1), lq_d=_hex(q.D),
                lq_diag=doubles(diag), lq_upper=doubles(upper), lq_lower=doubles(lower),
                lq_rows=", ".join(str(int(r)) for r in rows) or "0",
                lq_cols=", ".join(str(int(c)) for c in cols) or "0",
                lq_values=doubles(values), lq_b=doubles(q.B), lq_c=doubles(q.C))


def _variable_rows(variables: Sequence[ControllerVariable]) -> tuple[str, str]:
    kinds = {"Real": "CTL_REAL", "Integer": "CTL_INTEGER", "String": "CTL_STRING"}
    causality = {"input": "CTL_INPUT", "output": "CTL_OUTPUT", "parameter": "CTL_PARAMETER"}
    defines, rows = [], []
    for v in variables:
        defines.append(f"#define CTL_VR_{v.name} {v.value_reference}")
        real = _hex(v.start) if v.type == "Real" else "0.0"
        integer = str(int(v.start)) if v.type == "Integer" else "0"
        string = c_string_literal(str(v.start)) if v.type == "String" else '""'
        flag = c_string_literal(v.flag) if v.flag else '""'
        rows.append(f"    {{{c_string_literal(v.name)}, {kinds[v.type]}, {causality[v.causality]}, {real}, {integer}, "
                    f"{string}, {int(v.baked)}, {flag}, {int(v.flag_reciprocal)}}},")
    return "\n".join(defines), "\n".join(rows)


def render_controller_data(*, session: LearningSession, variables: Sequence[ControllerVariable], model_bytes: bytes,
                           model_identifier: str, guid: str) -> str:
    """The text of ``controller_data.h``."""
    if [v.value_reference for v in variables] != list(range(len(variables))):
        raise ValueError("controller variables must be numbered 0, 1, ... in table order")
    c = session.config
    g = session.dmodel.as_filter()
    fingerprint = c.fingerprint()
    missing = [k for k in RUNTIME_FINGERPRINT_KEYS if k not in fingerprint]
    if missing:
        raise ValueError(f"SessionConfig.fingerprint() lacks {missing}, which the C controller writes")
    n_sections = g.sos.shape[0]
    sos_rows = ("\n".join("    {" + ", ".join(_hex(x) for x in row) + "}," for row in g.sos) if n_sections
                else "    {0.0, 0.0, 0.0, 0.0, 0.0, 0.0},")
    model_hex = [f"0x{b:02x}" for b in model_bytes] or ["0x00"]
    vr_defines, table = _variable_rows(variables)
    ascii_name = c.model.name.encode("ascii", "replace").decode().replace("\n", " ")
    period = next(float(v.start) for v in variables if v.name == "sample_period_s")
    coulomb = BasisSpec()               # the Coulomb terms' band and time constants (the session's defaults)
    lowpass = [lowpass_coefficients(t, session.dt) for t in coulomb.coulomb_time_constants_s]
    return Template(template_text("controller_data.h.in")).substitute(
        ffcore_version=ffcore.__version__,
        model_name=ascii_name.replace("*/", "* /"),
        model_name_c=c_string_literal(ascii_name),
        sample_rate_hz=repr(c.sample_rate_hz),
        profile_kind=c.profile_kind,
        design=c.initial,
        reference=c.reference,
        model_identifier=model_identifier,
        guid=guid,
        n=session.samples,
        sample_period=_hex(period),
        dt=_hex(session.dt),
        target=_hex(c.length_m),
        epsilon=_hex(c.epsilon_m),
        hold_from=-1 if session.hold_from is None else int(session.hold_from),
        # whatever the start law (update_law may change at run time; the C leaves the basis law's tail to theta)
        final_fixed=int(c.final_value != "free" and session.hold_from is not None),
        final_value=_hex(final_command(session.dmodel, c.length_m)),
        safe_alpha=_hex(safe_step(session.dmodel)),
        **_lq_fields(session),
        n_sections=n_sections,
        n_sections_alloc=max(n_sections, 1),
        gain=_hex(g.gain),
        shift=int(g.shift),
        sos=sos_rows,
        reference_values=_hex_array(session.reference),
        initial_command=_hex_array(session.design_command),
        basis_held=int(session.basis_held),
        basis_command=_hex_array(session.basis_base),
        basis_window=_hex_array(session.basis_window if session.basis_held else np.ones(session.samples)),
        fingerprint=c_string_literal(json.dumps(fingerprint)),
        model_file_size=len(model_bytes),
        model_file_size_alloc=max(len(model_bytes), 1),
        model_file_bytes="\n".join("    " + ", ".join(model_hex[i:i + 16]) + "," for i in range(0, len(model_hex), 16)),
        max_basis=BASIS_MAX_FUNCTIONS,
        basis_rtol=_hex(BASIS_RANK_RTOL),
        theta_rtol=_hex(THETA_RTOL),
        coulomb_band=_hex(coulomb.coulomb_band_m_s),
        n_lowpass=len(lowpass),
        n_lowpass_alloc=max(len(lowpass), 1),
        lowpass_b0=", ".join(_hex(b) for b, _ in lowpass) or "0.0",
        lowpass_a=", ".join(_hex(a) for _, a in lowpass) or "0.0",
        lowpass_names=", ".join(c_string_literal(coulomb_name(t)) for t in coulomb.coulomb_time_constants_s) or '""',
        n_variables=len(variables),
        vr_defines=vr_defines,
        variable_table=table,
    )
