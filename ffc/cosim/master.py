"""The co-simulation master: a plant FMU and the controller FMU, one trial per run.

Per step k (t_k = k h from an integer counter, never accumulated):

1. y_k = plant output (position at t_k),
2. controller input <- y_k, u_k = controller output (its command for sample k),
3. plant input <- u_k,
4. doStep(t_k, h) on both.

When both FMUs' functions are native code (not pythonfmu), the loop runs in C with the same calls
in the same order (:mod:`ffc.cosim.native_loop`): the same records, 1e5-1e6 steps/s instead of
about 1e4 through fmpy's Python wrappers. ``stepping="python"`` forces the Python loop.

The controller FMU updates its command at the end of the trial and writes its
learning-state file; the next run continues from it. All instances are
terminated and freed in ``finally`` (:class:`~ffc.cosim.fmu.Slave`).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ffcore.metrics import first_applied, settling
from ffcore.spec import CONTROLLER_ERROR, CONTROLLER_INPUT, CONTROLLER_OUTPUT, PLANT_INPUT, PLANT_OUTPUT

from .fmu import FMUError, FMUInfo, Slave, inspect_fmu
from .native_loop import LOOP_TERMINATE, drive_loop, loop_unavailable_reason, native_loop

__all__ = ["TrialRecord", "CosimSetup", "run_trial", "run_trials", "drive", "deferred_interrupt", "CONTROLLER_IO"]

CONTROLLER_IO = {"input": CONTROLLER_INPUT, "output": CONTROLLER_OUTPUT}
STEPPING = ("auto", "c", "python")
_CHUNK = 50_000   # samples per call of the C loop (Ctrl-C is looked at between calls)
_ACTIVE = threading.local()   # the running deferred_interrupt's flag: nested contexts share it
_PIECE = 4096     # samples per call of the C drive loop (about 0.1 s through a pythonfmu FMU)


@dataclass(frozen=True)
class TrialRecord:
    """All exchanged signals of one trial (sample k at t_k = k h)."""

    trial: int
    time: np.ndarray
    command: np.ndarray
    position: np.ndarray
    tracking_error: np.ndarray
    settle_s: float | None
    max_abs_error_m: float
    rms_error_m: float
    loop_seconds: float = float("nan")   # wall time of the stepping loop alone [s]
    target_m: float = float("nan")       # the move's final position y_d [m]
    epsilon_m: float = float("nan")      # the settling band [m]
    trial_samples: int = 0               # samples of the trial itself (the rest is a hold check)
    holds: bool | None = None            # the settling time holds (ffcore.holds), when judged
    hold_note: str = ""                  # why not, or what the record needed
    hold_too_short: bool = False         # judged on a record that ends before the model's tail has decayed
                                         # (HoldCheck.long_enough false, no explicit hold check)

    @classmethod
    def from_signals(cls, trial: int, time, command, position, tracking_error, *, target_m: float, epsilon_m: float,
                     trial_samples: int = 0, loop_seconds: float = float("nan")) -> "TrialRecord":
        """A trial's record and metrics from its signals (the master's, or a trial_NNN.csv read back).

        Settling counted from the first applied command sample (the one rule of :mod:`ffcore.metrics`)
        over the whole record (a hold check included); max and RMS of the controller's tracking error
        y - y* over the trial's first `trial_samples` samples (0: all of them).
        """
        u, y, e = (np.asarray(a, dtype=float) for a in (command, position, tracking_error))
        t = np.asarray(time, dtype=float)
        h = float(t[1] - t[0]) if t.size > 1 else 1.0
        st = settling(y, target_m, epsilon_m, h, start=first_applied(u))
        w = e[:trial_samples or e.size]
        return cls(trial=int(trial), time=t, command=u, position=y, tracking_error=e, settle_s=st.time_s,
                   max_abs_error_m=float(np.max(np.abs(w))), rms_error_m=float(np.sqrt(np.mean(w * w))),
                   loop_seconds=loop_seconds, target_m=float(target_m), epsilon_m=float(epsilon_m),
                   trial_samples=int(trial_samples))


@dataclass
class CosimSetup:
    """The two FMUs and how to wire and parameterise them."""

    plant: FMUInfo
    controller: FMUInfo
    plant_input: str = PLANT_INPUT
    plant_output: str = PLANT_OUTPUT
    plant_params: dict | None = None
    controller_params: dict | None = None
    step: float | None = None
    stop: float | None = None

    @classmethod
    def load(cls, plant: str | Path, controller: str | Path, *, plant_input=PLANT_INPUT, plant_output=PLANT_OUTPUT,
             plant_params=None, controller_params=None, step=None, stop=None) -> "CosimSetup":
        pp, cp = dict(plant_params or {}), dict(controller_params or {})
        p = inspect_fmu(plant, role="plant", inputs=[plant_input], outputs=[plant_output], parameters=list(pp))
        c = inspect_fmu(controller, role="controller", inputs=[CONTROLLER_IO["input"]],
                        outputs=[CONTROLLER_OUTPUT, CONTROLLER_ERROR], parameters=list(cp),
                        other_outputs=["trial", "trial_samples"])
        return cls(p, c, plant_input, plant_output, pp, cp, step, stop)


def _run_length(setup: CosimSetup, n_trial: int, h: float, hold_s: float) -> int:
    """Steps of one run: the trial (or the stop time), plus the hold check."""
    n = n_trial if setup.stop is None else int(round(setup.stop / h))
    if hold_s > 0:
        n += int(math.ceil(hold_s / h - 1e-9))
    if n <= 0:
        raise FMUError(f"stop time {setup.stop!r} s gives no step at the step size {h!r} s")
    return n


def _nonfinite(setup: CosimSetup, y: float, tk: float) -> FMUError:
    return FMUError(f"{setup.plant.name}: output {setup.plant_output!r} is {y!r} at t = {tk!r} s")


def run_trial(setup: CosimSetup, *, progress=None, stepping: str = "auto", hold_s: float = 0.0) -> TrialRecord:
    """One co-simulation run (one trial). Ctrl-C is deferred to a step boundary (:func:`deferred_interrupt`).

    `stepping`: "auto" (the C loop when both FMUs are native code and a C compiler is here, else
    Python), "c" (the C loop or FMUError saying why not) or "python". `hold_s` [s] > 0 plays on for
    that long after the trial (the controller holds the final value of the command it played): an
    explicit hold check of the settling band. `progress(line)` is told when a stop time ends the run before
    the trial's last sample (the trial is then incomplete, and the controller does not update its command).
    """
    if stepping not in STEPPING:
        raise FMUError(f"stepping = {stepping!r}; expected one of {STEPPING}")
    cparams = dict(setup.controller_params or {})
    if setup.step is not None:
        cparams["sample_period_s"] = setup.step
    with deferred_interrupt() as interrupt, Slave(setup.controller, "controller", start_values=cparams) as ctl:
        h = float(ctl.start_value("sample_period_s"))
        if not (h > 0 and math.isfinite(h)):
            raise FMUError(f"{setup.controller.name}: sample_period_s = {h!r} must be a positive number of seconds")
        n_trial = int(ctl.get("trial_samples"))
        n = _run_length(setup, n_trial, h, hold_s)
        trial = int(ctl.get("trial"))
        target = float(ctl.start_value("length_m"))
        eps = float(ctl.start_value("epsilon_m"))
        with Slave(setup.plant, "plant", start_values=dict(setup.plant_params or {}), stop_time=n * h) as plant:
            y_vr, u_vr = plant.vr(setup.plant_output), plant.vr(setup.plant_input)
            cy, cu, ce = ctl.vr(CONTROLLER_INPUT), ctl.vr(CONTROLLER_OUTPUT), ctl.vr(CONTROLLER_ERROR)
            t = np.arange(n) * h
            u = np.empty(n)
            y = np.empty(n)
            e = np.empty(n)
            fast = native_loop(plant, ctl) if stepping != "python" else None
            if stepping == "c" and fast is None:
                raise FMUError("the C stepping loop cannot run these FMUs: "
                               + (loop_unavailable_reason() or "one of them is a pythonfmu FMU (Python inside)"))
            t_loop = time.perf_counter()
            if fast is not None:
                for k0 in range(0, n, _CHUNK):
                    if interrupt.requested:
                        raise KeyboardInterrupt(f"trial {trial} interrupted at sample {k0} of {n}")
                    stop = fast.run(plant_input=u_vr, plant_output=y_vr, ctl_input=cy, ctl_output=cu, ctl_error=ce,
                                    k0=k0, k1=min(n, k0 + _CHUNK), h=h, y=y, u=u, e=e)
                    if stop is not None:
                        if stop.code == LOOP_TERMINATE:
                            who = setup.plant if stop.fmu == 0 else setup.controller
                            raise FMUError(f"{who.name}: fmi3DoStep(t={stop.sample * h!r}) asked to terminate the "
                                           "simulation")
                        raise _nonfinite(setup, float(y[stop.sample]), stop.sample * h)
            else:
                for k in range(n):
                    if interrupt.requested:
                        raise KeyboardInterrupt(f"trial {trial} interrupted at sample {k} of {n}")
                    tk = k * h
                    y[k] = plant.get_real([y_vr])[0]
                    ctl.set_real([cy], [y[k]])
                    u[k] = ctl.get_real([cu])[0]
                    plant.set_real([u_vr], [u[k]])
                    plant.do_step(tk, h)
                    ctl.do_step(tk, h)
                    e[k] = ctl.get_real([ce])[0]  # the error the controller recorded for sample k
                    if not math.isfinite(y[k]):
                        raise _nonfinite(setup, float(y[k]), tk)
            t_loop = time.perf_counter() - t_loop
    if n < n_trial and progress is not None:
        progress(f"trial {trial}: stopped after {n} of {n_trial} samples: the trial is incomplete")
    return TrialRecord.from_signals(trial, t, u, y, e, target_m=target, epsilon_m=eps, trial_samples=min(n, n_trial),
                                    loop_seconds=t_loop)


def run_trials(setup: CosimSetup, trials: int, *, progress=print, on_trial=None, stepping: str = "auto",
               hold_s: float = 0.0, judge=None) -> list[TrialRecord]:
    """`trials` runs in a row, each continuing from the controller's learning-state file (`stepping`: see run_trial).

    `judge(record) -> (holds, note, too_short)` decides whether each trial's settling time holds
    (:mod:`ffcore.holds`) and whether the record was too short to tell (the record's ``holds``, ``hold_note``
    and ``hold_too_short``); `hold_s` is the explicit hold check of :func:`run_trial`.
    """
    if trials < 1:
        raise FMUError(f"trials must be at least 1, got {trials!r}")
    if not (setup.controller_params or {}).get("learning_state_file"):
        raise FMUError("the controller needs a learning_state_file to carry learning from one trial to the next")
    records = []
    # one deferral for the whole run (run_trial's own joins it): Ctrl-C during a trial stops it at a step
    # boundary (the trial incomplete, the learning state not advanced); Ctrl-C after a trial's last step
    # check, or while on_trial saves it, stops the run after that trial has been handed to on_trial
    with deferred_interrupt() as interrupt:
        for i in range(trials):
            rec = run_trial(setup, progress=progress, stepping=stepping, hold_s=hold_s)
            if judge is not None:
                holds, note, too_short = judge(rec)
                rec = replace(rec, holds=holds, hold_note=note, hold_too_short=too_short)
            records.append(rec)
            if on_trial is not None:
                on_trial(rec)
            st = "not settled" if rec.settle_s is None else f"{rec.settle_s * 1e3:.3f} ms"
            if rec.settle_s is not None and rec.holds is not None:
                st += ", holds" if rec.holds else f", does not hold: {rec.hold_note}"
            progress(f"trial {rec.trial} ({i + 1}/{trials}): max |y - y*| {rec.max_abs_error_m * 1e6:.3f} um, "
                     f"rms {rec.rms_error_m * 1e6:.3f} um, settle {st}")
            if interrupt.requested and i + 1 < trials:
                raise KeyboardInterrupt(f"interrupted after trial {rec.trial}")
    return records


class _Interrupt:
    """Set by the deferred SIGINT handler; checked by the master between FMI calls."""

    def __init__(self):
        self.requested = False


@contextlib.contextmanager
def deferred_interrupt():
    """Hold Ctrl-C (SIGINT) until the master checks for it, outside any FMU call.

    A KeyboardInterrupt raised inside a Python FMU's ``do_step`` (pythonfmu
    slaves run in the host interpreter) turns into ``fmi2Fatal``: the
    instance is lost, the process may crash on exit, and the master cannot tell
    an interrupt from a failure. Inside this context SIGINT only sets a flag;
    the master raises KeyboardInterrupt itself between steps. Outside the main
    thread (no signal handlers there) the context does nothing.

    Nested contexts share the outermost one's flag (:func:`run_trials` around
    :func:`run_trial`). When the outermost context ends without an exception
    but an interrupt was requested after the last check, KeyboardInterrupt is
    raised then: a Ctrl-C is never lost.
    """
    outer = getattr(_ACTIVE, "flag", None)
    if outer is not None:
        yield outer
        return
    flag = _Interrupt()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(_signum, _frame):
        flag.requested = True

    previous = signal.signal(signal.SIGINT, handler)
    _ACTIVE.flag = flag
    try:
        yield flag
    finally:
        _ACTIVE.flag = None
        signal.signal(signal.SIGINT, previous)
    if flag.requested:
        raise KeyboardInterrupt("interrupted")


def drive(plant: FMUInfo, u: np.ndarray, step: float, *, plant_input: str, plant_output: str,
          plant_params: dict | None = None, progress=None, chunk: int = 100_000, on_chunk=None,
          stepping: str = "auto") -> np.ndarray:
    """Open-loop experiment: apply the sampled command `u` (held over each `step`) and record the output.

    y[k] is the output at t_k = k * step, before u[k] acts (the same convention as
    :meth:`ffcore.plant.PhysicalPlant.simulate`). `on_chunk(k, y[:k])` is called every
    `chunk` samples so a long experiment can keep its partial data on disk.

    Per sample: get the output, set the input, doStep. `stepping`: "auto" (those calls from C,
    :func:`ffc.cosim.native_loop.drive_loop`, for any FMU including pythonfmu's, when a C compiler
    is here; else Python through fmpy), "c" (the C loop or FMUError saying why not) or "python".
    Both make the same calls in the same order: the same record, the same errors.

    Ctrl-C is deferred to the step boundary (:func:`deferred_interrupt`; the C loop looks at it
    every few thousand samples): the run then calls ``on_chunk(k, y[:k])`` with every sample
    recorded so far and raises KeyboardInterrupt; the FMU instance is terminated and freed normally.
    """
    u = np.ascontiguousarray(u, dtype=float)
    if not (step > 0 and math.isfinite(step)):
        raise FMUError(f"step must be a positive number of seconds, got {step!r}")
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise FMUError(f"chunk must be a positive number of samples, got {chunk!r}")
    if stepping not in STEPPING:
        raise FMUError(f"stepping = {stepping!r}; expected one of {STEPPING}")
    run = _OpenLoop(plant, plant_output, u, step, int(chunk), on_chunk, progress)
    with deferred_interrupt() as interrupt, \
            Slave(plant, "plant", start_values=dict(plant_params or {}), stop_time=u.size * step) as fmu:
        fast = drive_loop(fmu) if stepping != "python" else None
        if stepping == "c" and fast is None:
            raise FMUError(f"the C stepping loop cannot drive {plant.name}: " + (
                loop_unavailable_reason() or "its binary does not export the FMI get, set and doStep functions"))
        if fast is None:
            run.python_steps(fmu, fmu.vr(plant_input), fmu.vr(plant_output), interrupt)
        else:
            run.c_steps(fast, fmu.vr(plant_input), fmu.vr(plant_output), interrupt)
    return run.y


@dataclass
class _OpenLoop:
    """One run of :func:`drive`: its record, and the two loops that fill it with the same FMI calls."""

    plant: FMUInfo
    output: str
    u: np.ndarray
    step: float
    chunk: int
    on_chunk: object
    progress: object

    def __post_init__(self):
        self.y = np.empty(self.u.size)

    def diverged(self, k: int) -> FMUError:
        return FMUError(f"{self.plant.name}: output {self.output!r} is {float(self.y[k])!r} at t = {k * self.step!r} s "
                        f"(the plant diverged under the experiment)")

    def interrupted(self, k: int):
        if self.on_chunk is not None:
            self.on_chunk(k, self.y[:k])
        raise KeyboardInterrupt(f"interrupted at sample {k} of {self.u.size} (t = {k * self.step!r} s)")

    def chunk_done(self, k: int) -> None:
        if self.on_chunk is not None:
            self.on_chunk(k, self.y[:k])
        if self.progress is not None:
            self.progress(f"{k}/{self.u.size} samples ({100 * k / self.u.size:.0f} %)")

    def python_steps(self, fmu: Slave, u_vr: int, y_vr: int, interrupt) -> None:
        u, y, step = self.u, self.y, self.step
        for k in range(u.size):
            y[k] = fmu.get_real([y_vr])[0]
            if not math.isfinite(y[k]):
                raise self.diverged(k)
            if interrupt.requested:
                self.interrupted(k)
            fmu.set_real([u_vr], [float(u[k])])
            fmu.do_step(k * step, step)
            if (k + 1) % self.chunk == 0:
                self.chunk_done(k + 1)

    def c_steps(self, fast, u_vr: int, y_vr: int, interrupt) -> None:
        n, k = self.u.size, 0
        while k < n:
            if interrupt.requested:
                self.interrupted(k)
            k1 = min(n, k + _PIECE, (k // self.chunk + 1) * self.chunk)
            stop = fast.run(input=u_vr, output=y_vr, k0=k, k1=k1, h=self.step, u=self.u, y=self.y)
            if stop is not None:
                if stop.code == LOOP_TERMINATE:
                    raise FMUError(f"{self.plant.name}: fmi3DoStep(t={stop.sample * self.step!r}) asked to terminate "
                                   "the simulation")
                raise self.diverged(stop.sample)
            k = k1
            if k % self.chunk == 0:
                self.chunk_done(k)
