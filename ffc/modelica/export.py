"""Write the stage as a Modelica package (MSL 4.0.0 conventions).

The package holds:

* ``Stage``: the identified linear model, a block with
  ``Modelica.Blocks.Interfaces.RealInput u`` / ``RealOutput y`` [m], built as
  G(s) = k * prod_i N_i(s/w0) / D_i(s/w0): a cascade of first- and
  second-order sections (``SecondOrderSection``, ``FirstOrderSection``) in
  scaled time s' = s / w0, each with coefficients of order one. The
  polynomial in rad/s (coefficients spanning ~1e48 for the paper's model) is
  never formed. Sections are normalised to unit DC gain where they have no
  zero at the origin, so k is the DC gain.
* ``StageWithFriction``: :class:`ffcore.plant.PhysicalPlant` as equations,
  with the same parameter names as :class:`ffcore.plant.PlantParams`: the
  input delay ``delay(u, input_delay_s)``, the linear part with the mode
  shift, damping scale and DC gain error applied at export time (a scaled,
  balanced state space: ``der(x) = w0*(A*x + B*u_d)``), and the friction path
  m x_f'' + c x_f' + k x_f = -F(v) with
  F = (F_c + F_s exp(-(v/v_s)^2)) tanh(v/v_c) + b v, v the stage velocity.
  Friction acts continuously (ffcore holds it over ``substep_s``); encoder
  quantization and noise are not part of the block.

Numbers are written with Python's shortest round-trip representation, so the
file carries the model to the last bit of every coefficient.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass

import numpy as np

from ffcore.model import ContinuousModel, pair_roots
from ffcore.modelfile import ModelData
from ffcore.friction import FRICTION_LAW
from ffcore.plant import PARAM_INFO, PhysicalPlant, PlantParams

from .errors import ModelicaError
from .msl import MSL_VERSION

__all__ = ["Section", "sections", "export_package", "package_name"]


@dataclass(frozen=True)
class Section:
    """(b2 s'^2 + b1 s' + b0) / (s'^2 + a1 s' + a0), or (b1 s' + b0)/(s' + a0) when order == 1."""

    order: int
    a1: float
    a0: float
    b2: float
    b1: float
    b0: float
    poles: tuple[complex, ...]   # [rad/s]
    zeros: tuple[complex, ...]   # [rad/s]


def sections(poles, zeros, gain: float) -> tuple[float, float, list[Section]]:
    """Cascade of sections in scaled time: returns (w0 [rad/s], k, sections) with G(s) = k prod S_i(s/w0).

    Pole groups come from :func:`ffcore.model.pair_roots`; each zero group goes
    to the pole group nearest in natural frequency that has room, as in
    :class:`ffcore.model.ContinuousModel`.
    """
    poles = np.asarray(poles, dtype=complex)
    zeros = np.asarray(zeros, dtype=complex)
    w0 = float(10.0 ** np.round(np.log10(np.exp(np.mean(np.log(np.abs(poles)))))))
    pgroups = pair_roots(poles / w0)
    zgroups = pair_roots(zeros / w0) if zeros.size else []
    assigned: list[list[complex]] = [[] for _ in pgroups]
    for zg in sorted(zgroups, key=lambda g: -len(g)):
        order = np.argsort([abs(abs(pg[0]) - abs(zg[0])) for pg in pgroups], kind="stable")
        j = next((j for j in order if len(pgroups[j]) - len(assigned[j]) >= len(zg)), None)
        if j is not None:
            assigned[j].extend(zg)
        else:  # no section has room for the pair: split it
            for z in zg:
                j = next(j for j in order if len(pgroups[j]) - len(assigned[j]) >= 1)
                assigned[j].append(z)
    k = float(gain) * w0 ** (zeros.size - poles.size)
    out = []
    for pg, zg in zip(pgroups, assigned):
        den = np.real(np.poly(pg))
        num = np.real(np.poly(np.array(zg, dtype=complex))) if zg else np.array([1.0])
        if abs(num[-1]) > 0.0:  # unit DC gain
            c = den[-1] / num[-1]
            num = num * c
            k /= c
        num = np.concatenate([np.zeros(len(den) - len(num)), num])
        if len(pg) == 2:
            out.append(Section(2, float(den[1]), float(den[2]), float(num[0]), float(num[1]), float(num[2]),
                               tuple(pg * w0), tuple(np.array(zg, dtype=complex) * w0)))
        else:
            out.append(Section(1, 0.0, float(den[1]), 0.0, float(num[0]), float(num[1]),
                               tuple(pg * w0), tuple(np.array(zg, dtype=complex) * w0)))
    return w0, k, out


def package_name(model_name: str) -> str:
    """A Modelica identifier from a model name: 'wen-potsaid-2004-stage' -> 'WenPotsaid2004Stage'."""
    words = [w for w in "".join(ch if ch.isalnum() else " " for ch in model_name).split() if w]
    name = "".join(w[:1].upper() + w[1:] for w in words) or "Stage"
    return name if name[0].isalpha() else "M" + name


def _num(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write the non-finite number {x!r} to Modelica")
    text = repr(x)
    return text[:-2] if text.endswith(".0") and "e" not in text else text


def _s(text: str) -> str:
    """A Modelica string literal."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _root(z: complex) -> str:
    z = complex(z)
    return f"{z.real:.6g}" if z.imag == 0 else f"{z.real:.6g} +- {abs(z.imag):.6g}j"


def _describe(group) -> str:
    if len(group) == 0:
        return ""
    z = complex(group[0])
    wn = abs(z)
    if len(group) == 2 and z.imag != 0:
        return f"{_root(z)} rad/s ({wn / (2 * math.pi) / 1e3:.4g} kHz, zeta {-z.real / wn:.4g})"
    return " and ".join(_root(g) for g in group) + " rad/s"


def _vector(v) -> str:
    return "{" + ", ".join(_num(x) for x in np.ravel(v)) + "}"


def _matrix(M, indent: str) -> str:
    rows = [", ".join(_num(x) for x in row) for row in np.asarray(M)]
    return "[" + (";\n" + indent).join(rows) + "]"


def _html_table(data: ModelData) -> str:
    def rows(values):
        out = []
        for g in pair_roots(np.asarray(values)):
            out.append(f"<tr><td>{html.escape(_root(g[0]))}</td><td>{html.escape(_describe(g))}</td></tr>")
        return "".join(out)

    return ("<table border=\"1\"><tr><th>poles [rad/s]</th><th></th></tr>" + rows(data.poles) + "</table>"
            "<table border=\"1\"><tr><th>zeros [rad/s]</th><th></th></tr>" + rows(data.zeros) + "</table>")


def _source_html(data: ModelData, source_file: str | None) -> str:
    src = data.source or {}
    items = [f"<li>model <code>{html.escape(data.name)}</code>"
             + (f" from <code>{html.escape(source_file)}</code>" if source_file else "") + " (schema ffcore.model/1)</li>"]
    if data.description:
        items.append(f"<li>{html.escape(data.description)}</li>")
    for key in ("citation", "table", "notes"):
        if src.get(key):
            items.append(f"<li>{key}: {html.escape(str(src[key]))}</li>")
    for key, value in src.items():
        if key not in ("citation", "table", "notes"):
            items.append(f"<li>{html.escape(str(key))}: {html.escape(str(value))}</li>")
    return "<ul>" + "".join(items) + "</ul>"


_IN = ('    Modelica.Blocks.Interfaces.RealInput u(unit = "m") "Position command"\n'
       '      annotation(Placement(transformation(extent = {{-140, -20}, {-100, 20}})));\n')
_OUT = ('    Modelica.Blocks.Interfaces.RealOutput y(unit = "m") "Stage position"\n'
        '      annotation(Placement(transformation(extent = {{100, -10}, {120, 10}})));\n')


def _section_blocks(orders: set[int]) -> str:
    second = f'''  block SecondOrderSection
    "Second-order section (b2*s'^2 + b1*s' + b0)/(s'^2 + a1*s' + a0) in scaled time s' = s/w0"
    extends Modelica.Blocks.Interfaces.SISO;
    parameter Modelica.Units.SI.AngularFrequency w0 "Time scale: s' = s/w0";
    parameter Real a1 "Denominator coefficient of s'";
    parameter Real a0 "Denominator constant term";
    parameter Real b2 = 0 "Numerator coefficient of s'^2";
    parameter Real b1 = 0 "Numerator coefficient of s'";
    parameter Real b0 "Numerator constant term";
    Real x1(start = 0, fixed = true) "First state";
    Real x2(start = 0, fixed = true) "Second state, der(x1)/w0";
  equation
    der(x1) = w0*x2;
    der(x2) = w0*(u - a0*x1 - a1*x2);
    y = (b0 - b2*a0)*x1 + (b1 - b2*a1)*x2 + b2*u;
    annotation(Documentation(info = {_s("<html><p>Controllable canonical form of one second-order section in scaled "
                                         "time t' = w0*t. With coefficients of order one the section is well "
                                         "conditioned whatever w0 is.</p></html>")}));
  end SecondOrderSection;
'''
    first = '''  block FirstOrderSection "First-order section (b1*s' + b0)/(s' + a0) in scaled time s' = s/w0"
    extends Modelica.Blocks.Interfaces.SISO;
    parameter Modelica.Units.SI.AngularFrequency w0 "Time scale: s' = s/w0";
    parameter Real a0 "Denominator constant term";
    parameter Real b1 = 0 "Numerator coefficient of s'";
    parameter Real b0 "Numerator constant term";
    Real x(start = 0, fixed = true) "State";
  equation
    der(x) = w0*(u - a0*x);
    y = (b0 - b1*a0)*x + b1*u;
  end FirstOrderSection;
'''
    return "\n".join(text for order, text in ((2, second), (1, first)) if order in orders)


def _stage_block(data: ModelData, source_html: str) -> str:
    w0, k, secs = sections(data.poles, data.zeros, data.gain)
    lines = [f"  block Stage {_s(data.description or 'Identified servo stage')}",
             "    extends Modelica.Blocks.Icons.Block;",
             f"    parameter Modelica.Units.SI.AngularFrequency w0 = {_num(w0)} \"Time scale of the sections: s' = s/w0\";",
             f"    parameter Real k = {_num(k)} \"Gain: G(s) = k*product of the sections (the DC gain when no "
             "section has a zero at s = 0)\";",
             _IN + _OUT.rstrip("\n")]
    for i, sec in enumerate(secs, 1):
        desc = f"poles {_describe(sec.poles)}" + (f"; zeros {_describe(sec.zeros)}" if len(sec.zeros) else "")
        if sec.order == 2:
            mods = (f"w0 = w0, a1 = {_num(sec.a1)}, a0 = {_num(sec.a0)}, b2 = {_num(sec.b2)}, "
                    f"b1 = {_num(sec.b1)}, b0 = {_num(sec.b0)}")
            lines.append(f"    SecondOrderSection s{i}({mods}) {_s(desc)};")
        else:
            mods = f"w0 = w0, a0 = {_num(sec.a0)}, b1 = {_num(sec.b1)}, b0 = {_num(sec.b0)}"
            lines.append(f"    FirstOrderSection s{i}({mods}) {_s(desc)};")
    lines.append("  equation")
    lines.append("    s1.u = k*u;")
    for i in range(1, len(secs)):
        lines.append(f"    connect(s{i}.y, s{i + 1}.u);")
    lines.append(f"    y = s{len(secs)}.y;")
    info = ("<html><p>The identified linear stage: position command u [m] to encoder position y [m].</p>"
            f"<p>Source:</p>{source_html}"
            "<p>Form: G(s) = k &prod;<sub>i</sub> N<sub>i</sub>(s/w0)/D<sub>i</sub>(s/w0), a cascade of first- and "
            f"second-order sections in scaled time s' = s/w0 (w0 = {_num(w0)} rad/s), every coefficient of order "
            "one. The model is never expanded into one polynomial in rad/s, whose coefficients would span many "
            "decades (about 1e48 for a 10th-order stage) and lose the zeros. Sections without a zero at s = 0 "
            "have unit DC gain, so k is the DC gain. Written by ffcore (ffc export-modelica) for the Modelica "
            f"Standard Library {MSL_VERSION}.</p>{_html_table(data)}</html>")
    lines.append(f"    annotation(Documentation(info = {_s(info)}), __ffcore(modelName = {_s(data.name)}));")
    lines.append("  end Stage;")
    return "\n".join(lines) + "\n"


def _friction_law(p: PlantParams) -> tuple[str, str]:
    """The friction law's parameter declarations and equation, rendered from ffcore.friction.FRICTION_LAW
    (the law the C engine's plant_friction_force is generated from) and the units of PARAM_INFO."""
    si = {"N": "Force", "m/s": "Velocity", "N.s/m": "TranslationalDampingConstant"}
    decl = "".join(f"    parameter Modelica.Units.SI.{si[PARAM_INFO[name][0]]} {name} = {_num(getattr(p, name))} "
                   f"{_s(PARAM_INFO[name][1].rsplit(' [', 1)[0])};\n" for name in FRICTION_LAW.parameters)
    return decl, f"    f = {FRICTION_LAW.modelica_expression()};"


def _friction_block(data: ModelData, params: PlantParams, mode_hz: float, source_html: str) -> str:
    model = ContinuousModel.from_data(data)
    try:
        mm = PhysicalPlant(model, params, mode_hz=mode_hz).mismatched
    except ZeroDivisionError:
        raise ModelicaError("StageWithFriction cannot be built for a model with zero DC gain (ffcore.plant scales "
                         "the mismatched model to the DC gain)") from None
    n = mm.order
    p = params
    law_decl, law_eq = _friction_law(p)
    ind = " " * 6
    si = "Modelica.Units.SI."
    info = ("<html><p>The stage with friction on the servo path, plant/model mismatch and an input delay: the "
            "equations of ffcore.plant.PhysicalPlant, with the same parameter names (SI units).</p>"
            "<ul><li>y = G<sub>p</sub> u(t - input_delay_s) + x_f, where G<sub>p</sub> is the identified model "
            f"with the mode nearest {mode_hz:g} Hz shifted by mode_frequency_shift and its damping scaled by "
            "mode_damping_scale, and the DC gain scaled by 1 + dc_gain_error. <b>These three are applied at export "
            "time</b> to the state space A, B, C, D below (a scaled, balanced realisation, der(x) = w0*(A*x + "
            "B*u_d)); they appear here as final parameters for the record.</li>"
            "<li>Friction is a force on the stage inside the position loop, rejected through the loop's process "
            "sensitivity: mass_kg*der(v_f) = -f - damping_n_s_m*v_f - servo_stiffness_n_m*x_f, mass_kg = "
            "servo_stiffness_n_m/(2 pi servo_bandwidth_hz)^2.</li>"
            "<li>f = (coulomb_n + stribeck_n exp(-(v/stribeck_velocity_m_s)^2)) tanh(v/stick_velocity_m_s) + "
            "viscous_n_s_m v, with v the stage velocity: the linear part's rate C*der(x) (at the held input, "
            "without the feedthrough's derivative) plus v_f.</li>"
            "<li>Differences from ffcore: friction acts continuously here, while ffcore holds it over sub-steps "
            f"of substep_s = {_num(p.substep_s)} s; encoder quantization and measurement noise are not modelled "
            "in this block.</li></ul>"
            f"<p>Source of the linear model:</p>{source_html}<p>Written by ffcore (ffc export-modelica) for the "
            f"Modelica Standard Library {MSL_VERSION}.</p></html>")
    return f'''  block StageWithFriction
    "Stage with friction on the servo path, mode and DC gain mismatch, input delay (ffcore.plant.PhysicalPlant)"
    extends Modelica.Blocks.Icons.Block;
{law_decl}    parameter {si}TranslationalSpringConstant servo_stiffness_n_m = {_num(p.servo_stiffness_n_m)} "Position-loop stiffness k seen by a force on the stage";
    parameter {si}Frequency servo_bandwidth_hz = {_num(p.servo_bandwidth_hz)} "Natural frequency of the force-to-position path";
    parameter Real servo_damping = {_num(p.servo_damping)} "Damping ratio of the force-to-position path";
    parameter {si}Time input_delay_s = {_num(p.input_delay_s)} "Input delay (0: none)";
    final parameter Real mode_frequency_shift = {_num(p.mode_frequency_shift)} "Relative shift of the mode near {mode_hz:g} Hz (applied at export to A, B, C, D)";
    final parameter Real mode_damping_scale = {_num(p.mode_damping_scale)} "Factor on that mode's damping ratio (applied at export)";
    final parameter Real dc_gain_error = {_num(p.dc_gain_error)} "Relative DC gain error (applied at export)";
    final parameter {si}Mass mass_kg = servo_stiffness_n_m/(2*Modelica.Constants.pi*servo_bandwidth_hz)^2 "Mass of the force-to-position path, k/w_n^2";
    final parameter {si}TranslationalDampingConstant damping_n_s_m = 2*servo_damping*servo_stiffness_n_m/(2*Modelica.Constants.pi*servo_bandwidth_hz) "Damping of the force-to-position path, 2 zeta k/w_n";
    final parameter {si}AngularFrequency w0 = {_num(mm.time_scale)} "Time scale of the state space: t' = w0*t";
    final parameter Real A[{n}, {n}] = {_matrix(mm.A, ind)} "Scaled, balanced state matrix of the linear part (mismatch applied)";
    final parameter Real B[{n}] = {_vector(mm.B)} "Input vector (scaled time)";
    final parameter Real C[{n}] = {_vector(mm.C)} "Output vector [m]";
    final parameter Real D = {_num(mm.D)} "Feedthrough";
{_IN}{_OUT}    Real u_d(unit = "m") "Command after the input delay";
    Real x[{n}](each start = 0, each fixed = true) "State of the linear part";
    {si}Position x_f(start = 0, fixed = true) "Displacement of the friction path";
    {si}Velocity v_f(start = 0, fixed = true) "Velocity of the friction path";
    {si}Velocity v "Stage velocity";
    {si}Force f "Friction force";
  equation
    if input_delay_s > 0 then
      u_d = delay(u, input_delay_s);
    else
      u_d = u;
    end if;
    der(x) = w0*(A*x + B*u_d);
    v = C*der(x) + v_f;
{law_eq}
    der(x_f) = v_f;
    der(v_f) = (-f - damping_n_s_m*v_f - servo_stiffness_n_m*x_f)/mass_kg;
    y = C*x + D*u_d + x_f;
    annotation(Documentation(info = {_s(info)}));
  end StageWithFriction;
'''


def export_package(data: ModelData, params: PlantParams, *, package: str | None = None, mode_hz: float = 6944.0,
                   source_file: str | None = None) -> str:
    """Modelica source of a package with ``Stage`` and ``StageWithFriction`` (see the module doc).

    Parameters
    ----------
    data : ModelData
        The linear model (poles, zeros [rad/s], gain).
    params : PlantParams
        Friction, servo path, mismatch and delay of ``StageWithFriction``.
    package : str, optional
        Package name (default from the model name, :func:`package_name`).
    mode_hz : float
        The mode that ``mode_frequency_shift`` moves [Hz] (as in :class:`~ffcore.plant.PhysicalPlant`).
    source_file : str, optional
        The model file's name, for the documentation.
    """
    name = package or package_name(data.name)
    if not (name.isidentifier() and name.isascii()):
        raise ModelicaError(f"package name {name!r} is not a Modelica identifier")
    if data.poles.size == 0 or data.delay_s:
        kind = "a static gain" if data.poles.size == 0 else f"delay_s = {data.delay_s!r} s"
        raise ModelicaError(f"model {data.name!r} has {kind}: the Modelica export needs a model with poles and no delay")
    src = _source_html(data, source_file)
    info = ("<html><p>Servo stage model exported by ffcore (Wen &amp; Potsaid, \"An Experimental Study of a High "
            "Performance Motion Control System\"): <code>Stage</code> is the identified linear model, "
            "<code>StageWithFriction</code> the simulated hardware (friction, mismatch, input delay).</p>"
            f"{src}<p>Units: SI (Modelica.Units.SI, MSL {MSL_VERSION}); positions in metres.</p></html>")
    return (f"within ;\npackage {name} {_s('Servo stage ' + data.name + ' (exported by ffcore)')}\n"
            "  extends Modelica.Icons.Package;\n\n"
            + _stage_block(data, src) + "\n" + _friction_block(data, params, mode_hz, src) + "\n"
            + _section_blocks({sec.order for sec in sections(data.poles, data.zeros, data.gain)[2]})
            + f"\n  annotation(uses(Modelica(version = {_s(MSL_VERSION)})), Documentation(info = {_s(info)}));\n"
            f"end {name};\n")
