"""The plant and the controller as an SSP 1.0 package that standard SSP tools run.

``SYSTEM.ssp`` (a zip)::

    SystemStructure.ssd          the system: components "plant" and "controller", their
                                 connectors, the loop's two connections, the default experiment
    resources/<plant>.fmu        the FMUs, as given
    resources/<controller>.fmu
    resources/plant.ssv          parameter values (one ParameterSet, named PARAMETER_SET,
    resources/controller.ssv     over both components), when any were given

The loop is ffc cosim's: plant output -> controller input ``position_m``,
controller output ``command_m`` -> plant input. A fixed-step SSP master that
steps every component and then passes outputs to inputs (Ecos) runs exactly
the schedule of :func:`ffc.cosim.run_trial`: at step k the controller sees
y(t_k) and the plant u_k. One whole trial lasts ``trial_samples *
sample_period_s`` (the default experiment's stop time, read from the
controller when the package is written).

Element names follow SSP 1.0 (namespaces ``http://ssp-standard.org/SSP1/...``
with the prefixes ``ssd``, ``ssc``, ``ssv`` the standard's examples use; some
tools, Ecos among them, read those prefixes literally).
"""

from __future__ import annotations

import io
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ffcore.atomic import write_bytes_atomic

from .cosim import CosimSetup, FMUError, Slave
from .cosim.master import CONTROLLER_IO

__all__ = ["PARAMETER_SET", "SspPackage", "write_ssp", "system_structure"]

PARAMETER_SET = "ffc"
_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
       "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
       "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
_SSC_TYPE = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer", "Int32": "Integer",
             "Int64": "Integer", "Int16": "Integer", "Int8": "Integer", "UInt32": "Integer", "UInt16": "Integer",
             "UInt8": "Integer", "UInt64": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
             "String": "String"}
_ZIP_DATE = (2020, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class SspPackage:
    """What :func:`write_ssp` wrote.

    Attributes
    ----------
    path : Path
    stop_time_s : float
        One whole trial: ``trial_samples * sample_period_s`` [s].
    step_s : float
        The controller's sample period, the communication step [s].
    parameter_set : str or None
        The name to pass to the tool (``--parameterSet``), None when no parameter was given.
    """

    path: Path
    stop_time_s: float
    step_s: float
    parameter_set: str | None


def _attrs(**kw) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None)


def _value(info, name: str, raw) -> tuple[str, str]:
    """(ssv element, value text) for parameter `name` of `info`, checked against its type."""
    v = info.variable(name)
    kind = _SSC_TYPE.get(v.type)
    if kind is None:
        raise FMUError(f"{info.name}: parameter {name!r} has type {v.type}, which SSP 1.0 cannot set")
    text = str(raw).strip()
    try:
        if kind == "Real":
            x = float(text)
            if not math.isfinite(x):
                raise ValueError
            return kind, repr(x)
        if kind == "Integer":
            return kind, str(int(float(text)) if float(text).is_integer() else int(text))
        if kind == "Boolean":
            low = text.lower()
            if low not in ("true", "false", "1", "0"):
                raise ValueError
            return kind, "true" if low in ("true", "1") else "false"
    except ValueError:
        raise FMUError(f"{info.name}: value {raw!r} for {v.type} parameter {name!r} is not valid") from None
    return kind, text


def _parameter_set(info, params: dict) -> str:
    rows = []
    for name, raw in params.items():
        kind, text = _value(info, name, raw)
        rows.append(f'    <ssv:Parameter{_attrs(name=name)}>\n      <ssv:{kind}{_attrs(value=text)}/>\n'
                    f'    </ssv:Parameter>\n')
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssv:ParameterSet xmlns:ssv="{_NS["ssv"]}" xmlns:ssc="{_NS["ssc"]}"'
            f'{_attrs(version="1.0", name=PARAMETER_SET)}>\n  <ssv:Parameters>\n{"".join(rows)}'
            f'  </ssv:Parameters>\n</ssv:ParameterSet>\n')


def _component(role: str, info, source: str, connectors: list[tuple[str, str]], ssv: str | None) -> str:
    conn = "".join(f'          <ssd:Connector{_attrs(name=n, kind=k)}>\n'
                   f'            <ssc:{_SSC_TYPE[info.variable(n).type]}/>\n          </ssd:Connector>\n'
                   for n, k in connectors)
    binding = ("" if ssv is None else f'        <ssd:ParameterBindings>\n          <ssd:ParameterBinding'
                                      f'{_attrs(source=ssv)}/>\n        </ssd:ParameterBindings>\n')
    return (f'      <ssd:Component{_attrs(name=role, type="application/x-fmu-sharedlibrary", source=source)}>\n'
            f'        <ssd:Connectors>\n{conn}        </ssd:Connectors>\n{binding}      </ssd:Component>\n')


def system_structure(setup: CosimSetup, *, sources: dict[str, str], bindings: dict[str, str | None],
                     stop_time_s: float) -> str:
    """The SystemStructure.ssd text for `setup` (`sources`/`bindings`: role -> path inside the package)."""
    p, c = setup.plant, setup.controller
    cin, cout = CONTROLLER_IO["input"], CONTROLLER_IO["output"]
    plant_conn = [(setup.plant_input, "input"), (setup.plant_output, "output")]
    ctl_conn = [(cin, "input"), (cout, "output")]
    ns = "".join(f" xmlns:{k}={quoteattr(v)}" for k, v in _NS.items())
    root = _attrs(version="1.0", name="ffcLearningLoop", generationTool="ffcore")
    system = _attrs(name="loop", description="plant FMU under the ffcore ILC controller FMU, one trial per run")
    feedback = _attrs(startElement="plant", startConnector=setup.plant_output, endElement="controller",
                      endConnector=cin)
    command = _attrs(startElement="controller", startConnector=cout, endElement="plant",
                     endConnector=setup.plant_input)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssd:SystemStructureDescription{ns}{root}>\n'
            f'  <ssd:System{system}>\n'
            f'    <ssd:Elements>\n'
            f'{_component("plant", p, sources["plant"], plant_conn, bindings["plant"])}'
            f'{_component("controller", c, sources["controller"], ctl_conn, bindings["controller"])}'
            f'    </ssd:Elements>\n    <ssd:Connections>\n'
            f'      <ssd:Connection{feedback}/>\n'
            f'      <ssd:Connection{command}/>\n'
            f'    </ssd:Connections>\n  </ssd:System>\n'
            f'  <ssd:DefaultExperiment{_attrs(startTime=repr(0.0), stopTime=repr(stop_time_s))}/>\n'
            f'</ssd:SystemStructureDescription>\n')


def _trial(setup: CosimSetup) -> tuple[int, float]:
    """(trial_samples, sample_period_s) as the controller reports them with the given parameters."""
    params = dict(setup.controller_params or {})
    params.pop("learning_state_file", None)  # reading the trial length must not touch a campaign's state
    with Slave(setup.controller, "controller", start_values=params) as ctl:
        return int(ctl.get("trial_samples")), float(ctl.get("sample_period_s"))


def write_ssp(out: str | Path, setup: CosimSetup) -> SspPackage:
    """Write the SSP package of `setup` (its FMUs, wiring and parameters) to `out`, atomically.

    Raises
    ------
    FMUError
        A parameter value does not fit its variable's type, both FMUs have the same file name,
        or the controller refuses its parameters (its own message).
    """
    out = Path(out)
    p, c = setup.plant, setup.controller
    if p.path.name == c.path.name:
        raise FMUError(f"plant and controller are both named {p.path.name!r}; rename one (the package "
                       "keeps the FMUs' file names under resources/)")
    sources = {"plant": f"resources/{p.path.name}", "controller": f"resources/{c.path.name}"}
    members = {sources["plant"]: p.path.read_bytes(), sources["controller"]: c.path.read_bytes()}
    bindings: dict[str, str | None] = {}
    for role, info, params in (("plant", p, setup.plant_params), ("controller", c, setup.controller_params)):
        if params:
            bindings[role] = f"resources/{role}.ssv"
            members[bindings[role]] = _parameter_set(info, params).encode("utf-8")
        else:
            bindings[role] = None
    samples, step = _trial(setup)
    stop = samples * step
    members["SystemStructure.ssd"] = system_structure(setup, sources=sources, bindings=bindings,
                                                      stop_time_s=stop).encode("utf-8")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(members):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, members[name])
    write_bytes_atomic(out, buf.getvalue())
    return SspPackage(path=out, stop_time_s=stop, step_s=step,
                      parameter_set=PARAMETER_SET if any(bindings.values()) else None)
