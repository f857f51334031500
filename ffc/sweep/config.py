"""Sweep files (TOML) and ``--param`` flags into a :class:`~ffc.sweep.spec.SweepSpec`.

A sweep file::

    [sweep]
    sampling = "lhs"          # or "grid" (default)
    samples = 200             # Latin hypercube only
    seed = 1
    model = "stage.json"      # model file for the design and the learning (default: the paper's stage)

    [settings]                # any name of ffc.sweep.spec.SETTINGS, held fixed
    design = "aci"
    iterations = 7

    [plant]                   # plant parameters held at one value
    base = "hardware"         # built-in stage: "hardware" (default) or "linear"
    stribeck_n = 2.0

    [params]                  # the swept parameters
    coulomb_n = "0:12:4"                         # LOW:HIGH:COUNT (evenly spaced, both ends included)
    mode_frequency_shift = [-0.02, 0.0, 0.02]    # explicit values
    dc_gain_error = {low = -0.01, high = 0.01}   # continuous range (Latin hypercube only)
    design = ["aci", "zpetc"]                    # settings may be swept too

    [fmu]                     # present: the plant is a vendor FMU, [plant] / [params] name its parameters
    plant = "AcmeServo.fmu"
    controller = "ILCController.fmu"
    input = "pos_ref"
    output = "pos_enc"

Relative paths are taken from the sweep file's folder. On the command line,
``--param NAME=LOW:HIGH:COUNT``, ``--param NAME=LOW:HIGH`` and
``--param NAME=v1,v2,...`` add or replace swept parameters, the setting flags
replace settings, ``--plant-param NAME=VALUE`` fixes a plant parameter.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ffcore import load_model
from ffcore.errors import FFCoreError
from ffcore.plant import HARDWARE_LIKE, PlantParams
from ffcore.spec import PLANT_INPUT, PLANT_OUTPUT
from ffcore.sampling import Interval, Levels, SamplingError, levels

from .spec import SETTING_BY_NAME, SETTING_NAMES, SETTINGS, SweepError, SweepSpec

__all__ = ["Overrides", "load_spec", "parse_param", "parse_value"]

_SECTIONS = {"sweep": {"sampling", "samples", "seed", "model"}, "settings": set(SETTING_NAMES),
             "plant": None, "params": None, "fmu": {"plant", "controller", "input", "output"}}


@dataclass
class Overrides:
    """What the command line adds to (or replaces in) a sweep file; None = not given."""

    params: list[str] = field(default_factory=list)        # NAME=SPEC
    plant_params: list[str] = field(default_factory=list)  # NAME=VALUE
    settings: dict = field(default_factory=dict)           # name -> value (already typed)
    sampling: str | None = None
    samples: int | None = None
    seed: int | None = None
    model: str | None = None
    linear: bool = False
    fmu: str | None = None
    controller: str | None = None
    plant_input: str | None = None
    plant_output: str | None = None


def load_spec(path: str | Path | None, overrides: Overrides | None = None) -> SweepSpec:
    """The sweep of file `path` (or none) with the command line's `overrides`."""
    overrides = overrides or Overrides()
    raw, root = _read_file(path)
    src = _Source(where=f"sweep file {str(path)!r}" if path is not None else "command line", root=root)
    sweep = dict(raw.get("sweep", {}))
    plant_raw = dict(raw.get("plant", {}))
    model_path = overrides.model or (src.file_path(sweep["model"], "[sweep] model") if "model" in sweep else None)
    try:
        model = load_model(model_path).to_json()
    except FFCoreError as exc:
        raise SweepError(str(exc)) from None
    fmu, kinds, base = _plant(dict(raw.get("fmu", {})), plant_raw, overrides, src)
    plant = _PlantNames(kinds, "vendor FMU parameter" if fmu else "plant parameter")
    fixed = _fixed(plant_raw, overrides, plant, src)
    settings = {s.name: s.default for s in SETTINGS}
    for name, value in [*raw.get("settings", {}).items(), *overrides.settings.items()]:
        settings[name] = SETTING_BY_NAME[name].check(value)
    dims = _dims(raw.get("params", {}), overrides, plant)
    for name in dims:  # a swept name replaces its fixed value (every case sets it)
        fixed.pop(name, None)
    sampling, samples, seed = _sampling(sweep, overrides, dims)
    return SweepSpec(dims=tuple(dims.values()), settings=settings, model=model, kind="fmu" if fmu else "builtin",
                     sampling=sampling, samples=samples, seed=seed, base=base, fixed=fixed, fmu=fmu)


@dataclass(frozen=True)
class _Source:
    """Where the sweep's values come from, for messages and relative file names."""

    where: str
    root: Path

    def file_path(self, text, key) -> str:
        if not isinstance(text, str) or not text:
            raise SweepError(f"{self.where}: {key} must be a file name, got {text!r}")
        p = Path(text)
        return str(p if p.is_absolute() else self.root / p)


@dataclass(frozen=True)
class _PlantNames:
    """The plant's parameters (name -> Python type) and what to call them."""

    kinds: dict
    what: str

    def kind_of(self, name: str, where: str) -> type:
        """The type of a swept name: a plant parameter or a sweepable setting."""
        if name in self.kinds:
            return self.kinds[name]
        s = SETTING_BY_NAME.get(name)
        if s is None or not s.sweepable:
            sweepable = [st.name for st in SETTINGS if st.sweepable]
            raise SweepError(f"{where} {name!r} is unknown; valid names: {self.what}s {list(self.kinds)}; "
                             f"settings {sweepable}")
        return s.kind


def _read_file(path) -> tuple[dict, Path]:
    """The sweep file's TOML (checked keys) and the folder its relative names start from."""
    if path is None:
        return {}, Path.cwd()
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SweepError(f"sweep file {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SweepError(f"sweep file {str(path)!r} is not valid TOML: {exc}") from None
    _check_keys(raw, path)
    return raw, path.resolve().parent


def _plant(fmu_raw: dict, plant_raw: dict, overrides: Overrides, src: _Source):
    """(vendor FMU or None, parameter name -> type, base): the built-in stage or a vendor FMU."""
    plant_file = overrides.fmu or (src.file_path(fmu_raw["plant"], "[fmu] plant") if "plant" in fmu_raw else None)
    if plant_file is None:
        base = "linear" if overrides.linear else plant_raw.pop("base", "hardware")
        return None, {name: type(getattr(HARDWARE_LIKE, name)) for name in PlantParams.names()}, base
    controller = overrides.controller or (src.file_path(fmu_raw["controller"], "[fmu] controller")
                                          if "controller" in fmu_raw else None)
    if controller is None:
        raise SweepError("a vendor-FMU sweep needs the controller FMU (--controller ILCController.fmu)")
    p_in = overrides.plant_input or fmu_raw.get("input") or PLANT_INPUT
    p_out = overrides.plant_output or fmu_raw.get("output") or PLANT_OUTPUT
    from .fmuplant import load_fmu_plant  # fmpy only for FMU sweeps

    fmu = load_fmu_plant(plant_file, controller, str(p_in), str(p_out))
    base = plant_raw.pop("base", "hardware")
    if base != "hardware" or overrides.linear:
        raise SweepError("base / --linear choose the built-in stage's defaults; a vendor FMU has its own")
    return fmu, dict(fmu.parameters), base


def _fixed(plant_raw: dict, overrides: Overrides, plant: _PlantNames, src: _Source) -> dict:
    """The plant parameters held at one value: the file's [plant], then --plant-param."""
    fixed = {}
    for name, value in plant_raw.items():
        if name not in plant.kinds:
            raise SweepError(f"{src.where}: [plant] {name!r} is not a {plant.what}; valid names: {list(plant.kinds)}")
        fixed[name] = _typed(value, plant.kinds[name], f"[plant] {name}")
    for item in overrides.plant_params:
        name, value = _split(item, "--plant-param")
        if name not in plant.kinds:
            raise SweepError(f"--plant-param {name!r} is not a {plant.what}; valid names: {list(plant.kinds)}")
        fixed[name] = parse_value(value, plant.kinds[name], f"--plant-param {name}")
    return fixed


def _dims(params_raw: dict, overrides: Overrides, plant: _PlantNames) -> dict[str, Any]:
    """The swept parameters: the file's, then the command line's (replacing the same name)."""
    dims: dict[str, Any] = {}
    for name, value in params_raw.items():
        dims[name] = _dim(name, value, plant.kind_of(name, "[params]"), f"[params] {name}")
    for item in overrides.params:
        name, text = _split(item, "--param")
        dims[name] = parse_param(name, text, plant.kind_of(name, "--param"))
    for name, d in dims.items():
        if name in SETTING_BY_NAME:
            for v in (d.values if isinstance(d, Levels) else (d.low, d.high)):
                SETTING_BY_NAME[name].check(v)
    return dims


def _sampling(sweep: dict, overrides: Overrides, dims: dict) -> tuple[str, int | None, int]:
    """(sampling, samples, seed), checked against the swept dimensions."""
    sampling = overrides.sampling or sweep.get("sampling", "grid")
    samples = overrides.samples if overrides.samples is not None else sweep.get("samples")
    seed = overrides.seed if overrides.seed is not None else sweep.get("seed", 0)
    for label, v in (("samples", samples), ("seed", seed)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < (1 if label == "samples" else 0)):
            raise SweepError(f"{label} = {v!r}: expected an integer >= {1 if label == 'samples' else 0}")
    if sampling == "grid":
        for d in dims.values():
            if isinstance(d, Interval):
                raise SweepError(f"parameter {d.name!r} is a continuous range {d.low!r}..{d.high!r}; a grid needs "
                                 "levels: give NAME=LOW:HIGH:COUNT or a list of values (or use --sampling lhs)")
    return sampling, samples, seed


# ---------------------------------------------------------------------- values
def parse_param(name: str, text: str, kind: type) -> Levels | Interval:
    """``LOW:HIGH:COUNT`` (levels), ``LOW:HIGH`` (continuous range) or ``v1,v2,...`` for parameter `name`."""
    where = f"--param {name}"
    text = text.strip()
    if not text:
        raise SweepError(f"{where}: empty range; expected LOW:HIGH:COUNT, LOW:HIGH or v1,v2,...")
    try:
        if ":" in text:
            if kind not in (int, float):
                raise SweepError(f"{where}: a range LOW:HIGH needs a numeric parameter; give a list of values")
            parts = text.split(":")
            if len(parts) not in (2, 3):
                raise SweepError(f"{where}={text!r}: expected LOW:HIGH:COUNT or LOW:HIGH")
            low, high = (parse_value(p, float, where) for p in parts[:2])
            if len(parts) == 2:
                return Interval(name, low, high, integer=kind is int)
            count = parse_value(parts[2], int, f"{where} COUNT")
            return levels(name, low, high, count, integer=kind is int)
        items = [t.strip() for t in text.split(",")]
        if any(not t for t in items):
            raise SweepError(f"{where}={text!r}: a value in the list is empty")
        return Levels(name, tuple(parse_value(t, kind, where) for t in items))
    except SamplingError as exc:
        raise SweepError(str(exc)) from None


def parse_value(text: str, kind: type, where: str):
    """One value of type `kind` from text."""
    t = str(text).strip()
    try:
        if kind is bool:
            low = t.lower()
            if low not in ("true", "false", "1", "0"):
                raise ValueError
            return low in ("true", "1")
        if kind is int:
            v = float(t)
            if not v.is_integer():
                raise ValueError
            return int(v)
        if kind is float:
            v = float(t)
            if not math.isfinite(v):
                raise ValueError
            return v
        return t
    except ValueError:
        what = {bool: "true or false", int: "an integer", float: "a finite number"}[kind]
        raise SweepError(f"{where}: {t!r} is not {what}") from None


def _typed(value: Any, kind: type, where: str):
    """A TOML scalar as `kind`."""
    if isinstance(value, str):
        return parse_value(value, kind, where)
    if kind is bool and isinstance(value, bool):
        return value
    if kind in (int, float) and isinstance(value, (int, float)) and not isinstance(value, bool):
        return parse_value(repr(value), kind, where)
    raise SweepError(f"{where}: {value!r} is not a {kind.__name__}")


def _dim(name: str, value: Any, kind: type, where: str) -> Levels | Interval:
    """A [params] entry: a string (as on the command line), a list, a {low, high[, count]} table or a scalar."""
    try:
        if isinstance(value, str):
            return parse_param(name, value, kind)
        if isinstance(value, list):
            if not value:
                raise SweepError(f"{where}: empty list of values")
            return Levels(name, tuple(_typed(v, kind, where) for v in value))
        if isinstance(value, dict):
            extra = sorted(set(value) - {"low", "high", "count"})
            if extra or "low" not in value or "high" not in value:
                raise SweepError(f"{where}: expected {{low = ..., high = ...[, count = N]}}, got keys {sorted(value)}")
            if kind not in (int, float):
                raise SweepError(f"{where}: a range needs a numeric parameter; give a list of values")
            low, high = _typed(value["low"], float, where), _typed(value["high"], float, where)
            if "count" in value:
                return levels(name, low, high, _typed(value["count"], int, where), integer=kind is int)
            return Interval(name, low, high, integer=kind is int)
        return Levels(name, (_typed(value, kind, where),))
    except SamplingError as exc:
        raise SweepError(f"{where}: {exc}") from None


def _split(item: str, what: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name.strip():
        raise SweepError(f"{what} {item!r} must look like NAME=VALUE")
    return name.strip(), value


def _check_keys(raw: dict, path: Path) -> None:
    for key, value in raw.items():
        if key not in _SECTIONS:
            raise SweepError(f"sweep file {str(path)!r}: unknown section [{key}]; expected {sorted(_SECTIONS)}")
        if not isinstance(value, dict):
            raise SweepError(f"sweep file {str(path)!r}: {key} must be a table [{key}]")
        allowed = _SECTIONS[key]
        if allowed is not None:
            extra = sorted(set(value) - allowed)
            if extra:
                raise SweepError(f"sweep file {str(path)!r}: unknown key(s) {extra} in [{key}]; "
                                 f"expected {sorted(allowed)}")
