"""The stage-model JSON schema: read, validate and write.

A model file describes a single-input single-output, stable, continuous-time
servo model by its poles, zeros and gain, in rad/s. It is the one format every
part of ffcore reads (``ffc design``, ``ffc learn``, the FMUs) and the one that
identification writes.

Schema ``ffcore.model/1`` (JSON object)::

    {
      "schema": "ffcore.model/1",                 required, exactly this string
      "name": "wen-potsaid-stage",                required, non-empty string
      "description": "...",                       optional string
      "source": {...},                            optional object (citation, table, notes)
      "input_unit": "m", "output_unit": "m",      optional, default "m" (SI length)
      "poles_rad_s": [z, ...],                    required list (empty: a static gain)
      "zeros_rad_s": [z, ...],                    required list (may be empty)
      "dc_gain": 0.9665,                          G(0), output/input; see below
      "gain_rad_s": -458.59,                      k of G(s) = k prod(s - z_i)/prod(s - p_i)
      "delay_s": 1e-5,                            optional pure delay T >= 0 [s], default 0:
                                                  G(s) e^(-s T); ZOH needs a whole number of samples
      "identification": {...}                     optional object (written by ffc identify)
    }

Each pole or zero is a real number or an object ``{"re": x, "im": y}``; every
complex value must appear with its conjugate. At least one of ``dc_gain`` and
``gain_rad_s`` is required; when both are given they must agree to
:data:`GAIN_RTOL` (relative). All poles must lie in the open left half plane,
and there may be no more zeros than poles (the model must be proper). A model
with no poles (and so no zeros) is a static gain, ``G(s) = k``; with ``delay_s``
it is ``k e^(-s T)``, which the zero-order hold turns into ``k z^(-m)`` when
``T`` is ``m`` whole samples (what a co-simulation master sees of a feedthrough
FMU: ``y[k] = u[k - 1]``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_text_atomic
from .errors import ModelFileError

__all__ = [
    "SCHEMA",
    "GAIN_RTOL",
    "ModelData",
    "load_model",
    "parse_model",
    "save_model",
    "dumps_model",
    "default_model_path",
]

SCHEMA = "ffcore.model/1"
#: relative tolerance between ``dc_gain`` and the DC gain implied by ``gain_rad_s``
GAIN_RTOL = 1e-4
#: tolerance on the imaginary-part match of conjugate pairs (relative to |value|)
PAIR_RTOL = 1e-9

_KNOWN_KEYS = {
    "schema", "name", "description", "source", "input_unit", "output_unit",
    "poles_rad_s", "zeros_rad_s", "dc_gain", "gain_rad_s", "delay_s", "identification",
}


@dataclass(frozen=True)
class ModelData:
    """A validated model file.

    Attributes
    ----------
    name : str
        Short identifier.
    poles, zeros : ndarray of complex
        Poles and zeros [rad/s], conjugate pairs adjacent, sorted by frequency.
    dc_gain : float
        G(0) [output unit / input unit].
    gain : float
        k of G(s) = k prod(s - z_i) / prod(s - p_i), s in rad/s.
    delay_s : float
        Pure delay T of G(s) e^(-s T) [s] (0: none).
    description : str
    source : dict
    identification : dict
        Free-form record of how the model was obtained (may be empty).
    """

    name: str
    poles: np.ndarray
    zeros: np.ndarray
    dc_gain: float
    gain: float
    description: str = ""
    source: dict = field(default_factory=dict)
    identification: dict = field(default_factory=dict)
    input_unit: str = "m"
    output_unit: str = "m"
    delay_s: float = 0.0

    def to_json(self) -> dict:
        """Return the model as a JSON-ready dict in schema ``ffcore.model/1`` (``delay_s`` only when set)."""
        out = {
            "schema": SCHEMA,
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "input_unit": self.input_unit,
            "output_unit": self.output_unit,
            "poles_rad_s": [_encode(v) for v in self.poles],
            "zeros_rad_s": [_encode(v) for v in self.zeros],
            "dc_gain": float(self.dc_gain),
            "gain_rad_s": float(self.gain),
            "identification": self.identification,
        }
        if self.delay_s:
            out["delay_s"] = float(self.delay_s)
        return out


def default_model_path() -> Path:
    """Path of the paper's identified stage model shipped with ffcore.

    Installed, the repository's ``models/`` folder is the package ``ffcore.models``;
    run from a source checkout, it is the folder beside ``ffcore/``.
    """
    return models_dir() / "wen_potsaid_2004.json"


def models_dir() -> Path:
    """The folder holding the model files shipped with ffcore."""
    try:
        import ffcore.models as shipped  # the installed package data

        return Path(shipped.__file__).resolve().parent
    except ModuleNotFoundError:
        return Path(__file__).resolve().parent.parent / "models"


def load_model(path: str | os.PathLike | None = None) -> ModelData:
    """Read and validate a model file (the paper's stage when `path` is None).

    Raises
    ------
    ModelFileError
        The file cannot be read, is not JSON, or fails validation; the message
        names the file, the field and the offending value.

    Examples
    --------
    >>> data = load_model()            # the paper's stage (models/wen_potsaid_2004.json)
    >>> len(data.poles), len(data.zeros), data.dc_gain
    (10, 9, 0.9665)
    """
    path = default_model_path() if path is None else Path(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelFileError(f"model file {str(path)!r}: cannot be read ({exc.strerror})") from exc
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(
            f"model file {str(path)!r}: not valid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from exc
    try:
        return parse_model(raw)
    except ModelFileError as exc:
        raise ModelFileError(f"model file {str(path)!r}: {exc}") from None


def parse_model(raw: Any) -> ModelData:
    """Validate a decoded JSON object against schema ``ffcore.model/1``."""
    if not isinstance(raw, dict):
        raise ModelFileError(f"top level must be a JSON object, got {type(raw).__name__}")
    schema = raw.get("schema")
    if schema != SCHEMA:
        raise ModelFileError(f"field 'schema' must be {SCHEMA!r}, got {schema!r}")
    unknown = sorted(set(raw) - _KNOWN_KEYS)
    if unknown:
        raise ModelFileError(f"unknown field(s) {unknown}; expected only {sorted(_KNOWN_KEYS)}")
    name = _string(raw, "name", required=True)
    if not name.strip():
        raise ModelFileError("field 'name' must be a non-empty string, got ''")
    description = _string(raw, "description", required=False)
    input_unit = _string(raw, "input_unit", required=False) or "m"
    output_unit = _string(raw, "output_unit", required=False) or "m"
    source = _object(raw, "source")
    identification = _object(raw, "identification")

    poles = _roots(raw, "poles_rad_s", allow_empty=True)
    zeros = _roots(raw, "zeros_rad_s", allow_empty=True)
    if len(zeros) > len(poles):
        raise ModelFileError(
            f"field 'zeros_rad_s' has {len(zeros)} values but 'poles_rad_s' only {len(poles)}; "
            "a proper model needs no more zeros than poles"
        )
    for i, p in enumerate(poles):
        if p.real >= 0.0:
            raise ModelFileError(
                f"field 'poles_rad_s'[{i}] = {_fmt(p)} is not in the open left half plane; "
                "ffcore needs a stable model (real part < 0)"
            )

    dc = _number(raw, "dc_gain")
    gain = _number(raw, "gain_rad_s")
    if dc is None and gain is None:
        raise ModelFileError("one of the fields 'dc_gain' and 'gain_rad_s' is required; neither is present")
    ratio = _dc_per_unit_gain(poles, zeros)
    if gain is None:
        if dc == 0.0 or ratio == 0.0:
            raise ModelFileError(f"field 'dc_gain' = {dc!r} cannot fix the gain; give 'gain_rad_s' as well")
        gain = dc / ratio
    implied_dc = gain * ratio
    if dc is None:
        dc = implied_dc
    elif not math.isclose(implied_dc, dc, rel_tol=GAIN_RTOL, abs_tol=0.0):
        raise ModelFileError(
            f"field 'dc_gain' = {dc!r} does not match the DC gain {implied_dc!r} implied by "
            f"'gain_rad_s' = {gain!r} (relative tolerance {GAIN_RTOL})"
        )
    if gain == 0.0:
        raise ModelFileError("field 'gain_rad_s' = 0.0: a zero gain gives no model")
    delay = _number(raw, "delay_s") or 0.0
    if delay < 0.0:
        raise ModelFileError(f"field 'delay_s' = {delay!r} must be >= 0 [s]: a model cannot respond before its input")
    return ModelData(
        name=name, poles=poles, zeros=zeros, dc_gain=float(dc), gain=float(gain),
        description=description, source=source, identification=identification,
        input_unit=input_unit, output_unit=output_unit, delay_s=float(delay),
    )


def save_model(model: ModelData, path: str | os.PathLike) -> Path:
    """Write `model` to `path` atomically (whole file or nothing); returns the path."""
    path = Path(path)
    parse_model(json.loads(json.dumps(model.to_json())))  # refuse to write what we cannot read back
    write_text_atomic(path, dumps_model(model.to_json()))
    return path


def dumps_model(obj: dict) -> str:
    """JSON text with one pole or zero per line (diff-friendly)."""
    lines = ["{"]
    items = list(obj.items())
    for n, (key, value) in enumerate(items):
        comma = "," if n < len(items) - 1 else ""
        if key in ("poles_rad_s", "zeros_rad_s"):
            inner = ",\n".join("    " + json.dumps(v) for v in value)
            lines.append(f'  "{key}": [\n{inner}\n  ]{comma}' if value else f'  "{key}": []{comma}')
        else:
            text = json.dumps(value, indent=2).replace("\n", "\n  ")
            lines.append(f'  "{key}": {text}{comma}')
    lines.append("}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- helpers


def _dc_per_unit_gain(poles: np.ndarray, zeros: np.ndarray) -> float:
    """prod(-z)/prod(-p) evaluated factor by factor in a scaled variable (no overflow); 1 for a static gain."""
    if poles.size == 0:
        return 1.0
    scale = float(np.exp(np.mean(np.log(np.abs(poles)))))
    value = np.prod(-zeros / scale) / np.prod(-poles / scale) * scale ** (len(zeros) - len(poles))
    return float(value.real)


def _encode(v: complex) -> Any:
    v = complex(v)
    return float(v.real) if v.imag == 0.0 else {"re": float(v.real), "im": float(v.imag)}


def _fmt(v: complex) -> str:
    return repr(float(v.real)) if v.imag == 0 else f"{float(v.real)!r}{float(v.imag):+}j"


def _string(raw: dict, key: str, *, required: bool) -> str:
    if key not in raw:
        if required:
            raise ModelFileError(f"required field {key!r} is missing")
        return ""
    value = raw[key]
    if not isinstance(value, str):
        raise ModelFileError(f"field {key!r} must be a string, got {type(value).__name__} {value!r}")
    return value


def _object(raw: dict, key: str) -> dict:
    value = raw.get(key, {})
    if not isinstance(value, dict):
        raise ModelFileError(f"field {key!r} must be an object, got {type(value).__name__} {value!r}")
    return value


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _number(raw: dict, key: str) -> float | None:
    if key not in raw or raw[key] is None:
        return None
    value = raw[key]
    if not _is_number(value):
        raise ModelFileError(f"field {key!r} must be a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ModelFileError(f"field {key!r} must be finite, got {value!r}")
    return float(value)


def _roots(raw: dict, key: str, *, allow_empty: bool) -> np.ndarray:
    if key not in raw:
        raise ModelFileError(f"required field {key!r} is missing")
    items = raw[key]
    if not isinstance(items, list):
        raise ModelFileError(f"field {key!r} must be a list, got {type(items).__name__} {items!r}")
    if not items and not allow_empty:
        raise ModelFileError(f"field {key!r} must not be empty")
    values = []
    for i, item in enumerate(items):
        where = f"{key}[{i}]"
        if _is_number(item):
            v = complex(float(item), 0.0)
        elif isinstance(item, dict):
            if set(item) != {"re", "im"}:
                raise ModelFileError(
                    f"field {where} must have exactly the keys 're' and 'im', got {sorted(item)}"
                )
            re, im = item["re"], item["im"]
            if not (_is_number(re) and _is_number(im)):
                raise ModelFileError(f"field {where} must hold numbers, got re={re!r}, im={im!r}")
            v = complex(float(re), float(im))
        else:
            raise ModelFileError(
                f"field {where} must be a number or {{'re': x, 'im': y}}, got {type(item).__name__} {item!r}"
            )
        if not (math.isfinite(v.real) and math.isfinite(v.imag)):
            raise ModelFileError(f"field {where} must be finite, got {_fmt(v)}")
        values.append(v)
    return _pair_conjugates(np.array(values, dtype=complex), key)


def _pair_conjugates(values: np.ndarray, key: str) -> np.ndarray:
    """Check conjugate pairing; return values with pairs adjacent (positive imag first)."""
    real = [v for v in values if v.imag == 0.0]
    upper = [v for v in values if v.imag > 0.0]
    lower = [v for v in values if v.imag < 0.0]
    out: list[complex] = []
    for v in sorted(upper, key=abs):
        tol = PAIR_RTOL * abs(v)
        match = [j for j, w in enumerate(lower) if abs(w - v.conjugate()) <= tol]
        if not match:
            raise ModelFileError(
                f"field {key!r}: complex value {_fmt(v)} has no conjugate {_fmt(v.conjugate())}"
            )
        lower.pop(match[0])
        out.extend([v, v.conjugate()])
    if lower:
        raise ModelFileError(
            f"field {key!r}: complex value {_fmt(lower[0])} has no conjugate {_fmt(lower[0].conjugate())}"
        )
    out.extend(sorted(real, key=abs))
    return np.array(sorted_pairs(out), dtype=complex)


def sorted_pairs(values: list[complex]) -> list[complex]:
    """Order roots by natural frequency, keeping conjugate pairs adjacent."""
    groups: list[list[complex]] = []
    i = 0
    while i < len(values):
        if values[i].imag > 0:
            groups.append([values[i], values[i + 1]])
            i += 2
        else:
            groups.append([values[i]])
            i += 1
    groups.sort(key=lambda g: abs(g[0]))
    return [v for g in groups for v in g]
