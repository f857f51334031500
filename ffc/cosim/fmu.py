"""FMUs as the master sees them: checked before they run, every call checked while they run.

:func:`inspect_fmu` refuses, before anything is instantiated, an FMU whose
archive holds paths outside its folder, that is not co-simulation, has no
binary for this platform, or lacks the named variables (or has them with the
wrong causality or type). :class:`Slave` wraps fmpy's ``FMU2Slave`` /
``FMU3Slave`` so that every failing FMI call raises :class:`FMUError` naming
the FMU, the call and the FMU's own last log message.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from fmpy import extract, read_model_description
from fmpy import platform as fmpy_platform
from fmpy import platform_tuple as fmpy_platform_tuple
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave
from fmpy.model_description import ModelDescription

from ffcore.errors import FFCoreError

__all__ = ["FMUError", "FMUInfo", "inspect_fmu", "Slave"]


class FMUError(FFCoreError, RuntimeError):
    """An FMU is unusable as given, or one of its FMI calls failed."""


@dataclass
class FMUInfo:
    path: Path
    md: ModelDescription
    role: str

    @property
    def name(self) -> str:
        return f"{self.role} FMU {self.path.name!r}"

    @property
    def fmi3(self) -> bool:
        return self.md.fmiVersion.startswith("3")

    def variable(self, name: str):
        for v in self.md.modelVariables:
            if v.name == name:
                return v
        raise FMUError(f"{self.name} has no variable {name!r}")


def inspect_fmu(path, *, role: str, inputs=(), outputs=(), parameters=(), other_outputs=()) -> FMUInfo:
    """Check an FMU for use as `role` ("plant", "controller") with the named variables.

    Parameters
    ----------
    inputs, outputs : sequence of str
        Variables that must exist as Real (Float64 in FMI 3) with causality input / output.
    parameters : sequence of str
        Names the caller will set: they must exist and be settable (parameter or input).
    other_outputs : sequence of str
        Outputs of any type that must exist.
    """
    path = Path(path)
    label = f"{role} FMU {str(path)!r}"
    if not path.is_file():
        raise FMUError(f"{label} does not exist")
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except zipfile.BadZipFile:
        raise FMUError(f"{label} is not an FMU (not a zip archive)") from None
    for n in names:
        p = PurePosixPath(n.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts or (len(n) > 1 and n[1] == ":"):
            raise FMUError(f"{label} is refused: its archive holds the path {n!r} outside the FMU's folder")
    if "modelDescription.xml" not in names:
        raise FMUError(f"{label} is not an FMU: no modelDescription.xml")
    try:
        md = read_model_description(str(path), validate=True)
    except Exception as exc:  # fmpy raises plain exceptions for XSD and structure problems
        raise FMUError(f"{label}: invalid modelDescription.xml: {exc}") from None
    info = FMUInfo(path=path, md=md, role=role)
    if md.coSimulation is None:
        raise FMUError(f"{label} does not support co-simulation (FMI {md.fmiVersion}); the master needs a "
                       "co-simulation FMU")
    ident = md.coSimulation.modelIdentifier
    if md.fmiVersion.startswith("3"):
        plat, ext = fmpy_platform_tuple, {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}
    else:
        plat, ext = fmpy_platform, {"linux": ".so", "darwin": ".dylib", "win": ".dll"}
    suffix = next((e for k, e in ext.items() if plat.startswith(k) or k in plat), ".so")
    binary = f"binaries/{plat}/{ident}{suffix}"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise FMUError(f"{label} has no binary for this platform: {binary!r} is missing (it has: {have or 'none'})")
    real = ("Real", "Float64")
    for name in inputs:
        v = info.variable(name)
        if v.causality != "input" or v.type not in real:
            raise FMUError(f"{label}: variable {name!r} must be a Real input; it is a {v.type} {v.causality}")
        _require_scalar(label, v)
    for name in outputs:
        v = info.variable(name)
        if v.causality != "output" or v.type not in real:
            raise FMUError(f"{label}: variable {name!r} must be a Real output; it is a {v.type} {v.causality}")
        _require_scalar(label, v)
    for name in other_outputs:
        v = info.variable(name)
        if v.causality != "output":
            raise FMUError(f"{label}: variable {name!r} must be an output; its causality is {v.causality}")
    for name in parameters:
        v = info.variable(name)
        if v.causality not in ("parameter", "input"):
            raise FMUError(f"{label}: variable {name!r} cannot be set: its causality is {v.causality}")
    return info


def _require_scalar(label: str, v) -> None:
    """Refuse an FMI 3.0 array variable before anything runs (the master exchanges one scalar each way)."""
    dims = getattr(v, "dimensions", None) or []
    if dims:
        sizes = []
        for d in dims:
            size = d.start if d.start is not None else getattr(d.variable, "start", None)
            sizes.append(str(size) if size is not None else "?")
        raise FMUError(f"{label}: variable {v.name!r} is an array ({v.name}[{', '.join(sizes)}]); the master "
                       f"exchanges one scalar real {v.causality} with the plant: give a scalar variable")


@dataclass
class Slave:
    """One running instance of an FMU (FMI 2.0 or 3.0 co-simulation).

    Use as a context manager: terminate and free happen in ``finally``.
    """

    info: FMUInfo
    instance_name: str
    start_values: dict = field(default_factory=dict)
    start_time: float = 0.0
    stop_time: float | None = None
    messages: list = field(default_factory=list)

    def __enter__(self) -> "Slave":
        md = self.info.md
        self._dir = tempfile.mkdtemp(prefix="ffc-fmu-")
        extract(str(self.info.path), self._dir)
        self._vr = {v.name: v for v in md.modelVariables}
        self._initialized = False
        self._instantiated = False
        self._fatal = False       # an FMI call returned fatal: nothing more may be called
        try:
            if self.info.fmi3:
                self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=self._dir,
                                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.instance_name)
                self._call("instantiate", lambda: self.fmu.instantiate(loggingOn=True, logMessage=self._logger3))
            else:
                self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.instance_name)
                cb = fmi2CallbackFunctions()
                self._cb_logger = fmi2CallbackLoggerTYPE(self._logger2)
                cb.logger = self._cb_logger
                cb.allocateMemory = defaultCallbacks.allocateMemory
                cb.freeMemory = defaultCallbacks.freeMemory
                self._callbacks = cb
                self._call("fmi2Instantiate", lambda: self.fmu.instantiate(loggingOn=True, callbacks=cb))
            self._instantiated = True
            if self.info.fmi3:
                self._call("fmi3EnterInitializationMode",
                           lambda: self.fmu.enterInitializationMode(startTime=self.start_time, stopTime=self.stop_time))
            else:
                self._call("fmi2SetupExperiment",
                           lambda: self.fmu.setupExperiment(startTime=self.start_time, stopTime=self.stop_time))
                self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
            for name, value in self.start_values.items():
                self.set(name, value)
            self._call(("fmi3" if self.info.fmi3 else "fmi2") + "ExitInitializationMode", self.fmu.exitInitializationMode)
            self._initialized = True
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            self.close()
        except FMUError:
            if exc_type is None:  # a failed fmi2Terminate (the native controller: its state file) is the error
                raise
        return False

    def close(self) -> None:
        try:
            if getattr(self, "_fatal", False):
                # FMI: after fmi2Fatal no function of the FMU may be called again, not even
                # fmi2FreeInstance; the instance is abandoned (pythonfmu would free it twice)
                self._instantiated = False
            elif getattr(self, "_instantiated", False):
                try:
                    # FMI 2.0/3.0: after an Error status only Reset or FreeInstance may follow; an FMU that
                    # refuses Terminate there would hide the error that closed it
                    if self._initialized and not getattr(self, "_failed", False):
                        self._call("fmi3Terminate" if self.info.fmi3 else "fmi2Terminate", self.fmu.terminate)
                finally:
                    self.fmu.freeInstance()
                    self._instantiated = False
        finally:
            if getattr(self, "_dir", None):
                shutil.rmtree(self._dir, ignore_errors=True)
                self._dir = None

    # ------------------------------------------------------------------ logging
    def _logger2(self, env, instance, status, category, message):
        self.messages.append((int(status), _text(category), _text(message)))

    def _logger3(self, env, status, category, message):
        self.messages.append((int(status), _text(category), _text(message)))

    def _call(self, what: str, fn):
        try:
            return fn()
        except FFCoreError:
            raise
        except Exception as exc:
            status = getattr(exc, "status", None)
            if status == 4:  # fmi2Fatal / fmi3Fatal
                self._fatal = True
            elif status == 3:  # fmi2Error / fmi3Error
                self._failed = True
            # the FMU's own error lines first; wrappers (pythonfmu) add a generic fatal line after them
            errors = [m for s, _c, m in self.messages if s == 3]
            last = errors[-1] if errors else next((m for s, _c, m in reversed(self.messages) if s >= 2), None)
            reason = f"; the FMU logged: {last}" if last else ""
            raise FMUError(f"{self.info.name}: {what} failed ({exc}){reason}") from None

    # ------------------------------------------------------------------ variables
    def vr(self, name: str) -> int:
        v = self._vr.get(name)
        if v is None:
            raise FMUError(f"{self.info.name} has no variable {name!r}")
        return v.valueReference

    def set(self, name: str, value) -> None:
        v = self._vr.get(name)
        if v is None:
            raise FMUError(f"{self.info.name} has no variable {name!r}")
        f3 = self.info.fmi3
        kind = v.type
        try:
            if kind in ("Real", "Float64", "Float32"):
                val, fn, call = float(value), (self.fmu.setFloat64 if f3 else self.fmu.setReal), "SetReal"
            elif kind in ("Integer", "Int32", "Int64", "Int16", "Int8", "UInt32", "UInt64", "UInt16", "UInt8",
                          "Enumeration"):
                val = int(float(value))
                fn, call = ((self.fmu.setInt64 if kind == "Int64" else self.fmu.setInt32) if f3 else self.fmu.setInteger), "SetInteger"
            elif kind == "Boolean":
                words = {"1": True, "true": True, "yes": True, "0": False, "false": False, "no": False}
                val = value if isinstance(value, bool) else words.get(str(value).strip().lower())
                if val is None:
                    raise ValueError(value)
                fn, call = self.fmu.setBoolean, "SetBoolean"
            elif kind == "String":
                val, fn, call = str(value), self.fmu.setString, "SetString"
            else:
                raise FMUError(f"{self.info.name}: variable {name!r} has type {kind}, which the master cannot set")
        except ValueError:
            what = " (expected true or false, 1 or 0)" if kind == "Boolean" else ""
            raise FMUError(f"{self.info.name}: value {value!r} for {kind} variable {name!r} is not valid{what}") from None
        self._call(f"{'fmi3' if f3 else 'fmi2'}{call}({name}={val!r})", lambda: fn([v.valueReference], [val]))

    def get_real(self, vrs: list[int]) -> list[float]:
        fn = self.fmu.getFloat64 if self.info.fmi3 else self.fmu.getReal
        return self._call("getReal", lambda: fn(vrs))

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        fn = self.fmu.setFloat64 if self.info.fmi3 else self.fmu.setReal
        self._call("setReal", lambda: fn(vrs, values))

    def get(self, name: str):
        v = self._vr[name]
        f3 = self.info.fmi3
        if v.type in ("Real", "Float64"):
            return self.get_real([v.valueReference])[0]
        if v.type in ("Integer", "Int32"):
            return self._call("getInteger", lambda: (self.fmu.getInt32 if f3 else self.fmu.getInteger)([v.valueReference]))[0]
        if v.type == "Boolean":
            return self._call("getBoolean", lambda: self.fmu.getBoolean([v.valueReference]))[0]
        if v.type == "String":
            return self._call("getString", lambda: self.fmu.getString([v.valueReference]))[0]
        raise FMUError(f"{self.info.name}: cannot read variable {name!r} of type {v.type}")

    def do_step(self, t: float, h: float) -> None:
        if self.info.fmi3:
            res = self._call(f"fmi3DoStep(t={t!r}, h={h!r})",
                             lambda: self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h))
            terminate = res[1] if isinstance(res, tuple) and len(res) > 1 else False
            if terminate:
                raise FMUError(f"{self.info.name}: fmi3DoStep(t={t!r}) asked to terminate the simulation")
        else:
            self._call(f"fmi2DoStep(t={t!r}, h={h!r})",
                       lambda: self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h))

    def start_value(self, name: str):
        """The value the master will use: a start value given, else the FMU's declared start."""
        if name in self.start_values:
            return self.start_values[name]
        return self._vr[name].start


def _text(x) -> str:
    if isinstance(x, bytes):
        return x.decode("utf-8", "replace")
    if isinstance(x, ctypes.c_char_p):
        return (x.value or b"").decode("utf-8", "replace")
    return "" if x is None else str(x)
