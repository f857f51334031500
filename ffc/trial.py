"""A learning campaign on a real stage: the trial folder of ``ffc trial``.

The folder holds, for a campaign at trial k (the command to be played next):

* ``state.json``: the ``ffcore.learning/1`` state (the one the controller FMU
  reads: fingerprint, trial, command, history) plus ``session`` (everything
  the session is built from: the model, the move, the law, the limits) and
  ``trials`` (per finished trial: the measured file's hash, delay, offset,
  holds, the best command so far);
* ``command_000.csv`` .. ``command_k.csv`` (``time_s,command_m``);
* ``trials.csv`` (``trial, settle_s, max_abs_error_m, rms_error_m, delay_s,
  offset_m, holds``), one row per finished trial;
* ``record_NNN.csv`` (the aligned record of trial NNN on the command grid) and
  ``figures/trial_NNN_*.png``.

**Crash safety.** ``state.json`` is the single commit point, and it holds all
that the command files and ``trials.csv`` are made of. An update writes, in
order: the trial's figures and aligned record (files of a trial the state does
not count yet: a retry rewrites them), then ``state.json`` (atomic: whole or
not at all), then ``command_{k+1}.csv`` and ``trials.csv`` (atomic each). A
crash before the state is written leaves the campaign at trial k exactly as
it was; a crash after it leaves files that every ``ffc trial`` command
rewrites from the state before doing anything (:func:`open_campaign`). A
command file that exists but differs from the state is never rewritten: the
folder was edited or mixed with another, and that is an error.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ffcore.alignment import DEFAULT_MAX_DELAY_S, Alignment, Record, RecordError, align
from ffcore.atomic import write_text_atomic
from ffcore.errors import FFCoreError
from ffcore.limits import command_peaks, enforce, move_warning
from ffcore.modelfile import parse_model
from ffcore.session import SCHEMA, LearningSession, LearningStateError, SessionConfig, TrialSummary
from ffcore.spec import PLANT_INPUT, PLANT_OUTPUT

from .csvio import CSVError, read_columns, write_columns
from .outdir import OutputError

__all__ = ["Campaign", "TrialResult", "TrialFolderError", "init_campaign", "open_campaign", "update_campaign",
           "campaign_status", "read_record", "TRIALS_COLUMNS", "command_path"]

#: columns of trials.csv
TRIALS_COLUMNS = ("trial", "settle_s", "max_abs_error_m", "rms_error_m", "delay_s", "offset_m", "holds")
#: the divergence guard of ffcore.ilc.learn, for trials
GROWTH_TOLERANCE, PATIENCE = 0.05, 2


class TrialFolderError(FFCoreError, ValueError):
    """A trial folder is missing, from another campaign, or inconsistent."""


def command_path(folder: Path, k: int) -> Path:
    return Path(folder) / f"command_{k:03d}.csv"


def config_to_json(c: SessionConfig) -> dict:
    d = {f.name: getattr(c, f.name) for f in fields(c)}
    d["model"] = c.model.to_json()
    return d


def config_from_json(raw: dict) -> SessionConfig:
    try:
        d = dict(raw)
        d["model"] = parse_model(d["model"])
        return SessionConfig(**d)
    except (KeyError, TypeError) as exc:
        raise LearningStateError(f"the state's session block is incomplete or malformed: {exc}") from None


@dataclass
class Campaign:
    """An open trial folder: its session (at trial k) and the per-trial records."""

    folder: Path
    session: LearningSession
    trials: list = field(default_factory=list)   # dicts: trial, sha256, delay_s, offset_m, holds, settle_s, ...
    best_trial: int | None = None
    best_command: np.ndarray | None = None

    @property
    def state_path(self) -> Path:
        return self.folder / "state.json"

    def state_json(self) -> dict:
        s = self.session
        out = s.to_json()
        out["session"] = config_to_json(s.config)
        out["trials"] = self.trials
        out["best_trial"] = self.best_trial
        out["best_command_m"] = None if self.best_command is None else self.best_command.tolist()
        return out

    def commit(self) -> None:
        """Write state.json (the commit point), then the files made from it."""
        write_text_atomic(self.state_path, json.dumps(self.state_json()) + "\n")
        self.write_derived()

    def write_derived(self) -> None:
        """command_{k}.csv and trials.csv from the state (atomic each)."""
        s = self.session
        write_columns(command_path(self.folder, s.trial), ["time_s", PLANT_INPUT],
                      [np.arange(s.command.size) * s.dt, s.command])
        nan = float("nan")
        rows = self.trials
        write_columns(self.folder / "trials.csv", list(TRIALS_COLUMNS),
                      [[r["trial"] for r in rows], [nan if r["settle_s"] is None else r["settle_s"] for r in rows],
                       [r["max_abs_error_m"] for r in rows], [r["rms_error_m"] for r in rows],
                       [r["delay_s"] for r in rows], [r["offset_m"] for r in rows],
                       [float(bool(r["holds"])) for r in rows]])


def _read_command(path: Path) -> np.ndarray:
    cols = read_columns(path, ["time_s", PLANT_INPUT])
    return cols[PLANT_INPUT]


def init_campaign(folder, config: SessionConfig, *, start_filter=None) -> tuple[Campaign, list[str]]:
    """A new campaign in `folder` at trial 0; refuses a folder that already holds one. Returns it and its warnings.

    `start_filter` (:class:`ffcore.basis_ilc.BasisFilter`, the basis law's, learned on another move) gives
    the first command u* + Phi theta (checked against the drive's limits): the carry-over on a real stage.
    """
    folder = Path(folder)
    state = folder / "state.json"
    if state.exists():
        try:
            theirs = json.loads(state.read_text(encoding="utf-8")).get("fingerprint", {})
        except (OSError, json.JSONDecodeError, UnicodeDecodeError, AttributeError):
            theirs = None
        mine = config.fingerprint()
        if theirs == mine:
            raise TrialFolderError(f"{str(folder)!r} already holds this campaign; continue it with "
                                   f"`ffc trial update {folder} --measured RECORD.csv`")
        diff = sorted(k for k in set(mine) | set(theirs or {}) if mine.get(k) != (theirs or {}).get(k))
        k = diff[0] if diff else "schema"
        raise TrialFolderError(f"{str(folder)!r} holds a campaign from another spec or model ({k} is "
                               f"{(theirs or {}).get(k)!r} there but {mine.get(k)!r} here); choose another --out")
    session = LearningSession(config)
    if start_filter is not None:
        from .learning import filter_for

        session.set_theta(filter_for(start_filter, session, config.law).theta)
        enforce(session.command, session.dt, config.drive_limits, what="command_000 (u* + Phi theta of the filter)")
    camp = Campaign(folder, session)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        camp.commit()
    except OSError as exc:
        raise OutputError(f"trial folder {str(folder)!r} cannot be written: {exc.strerror or exc}") from exc
    warnings = [*session.warnings, move_warning(command_peaks(session.command, session.dt), config.length_m,
                                                what="command_000")]
    return camp, [w for w in warnings if w]


def open_campaign(folder, *, expect: dict | None = None) -> Campaign:
    """The campaign stored in `folder`, its derived files repaired from the state.

    `expect`: fingerprint entries the caller's flags ask for (a model hash, the
    spec); a state from another spec or model is refused naming the first difference.
    """
    folder = Path(folder)
    state = folder / "state.json"
    if not state.exists():
        raise TrialFolderError(f"{str(folder)!r} is not a trial folder (no state.json); start one with "
                               "`ffc trial init --out DIR`")
    try:
        raw = json.loads(state.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise LearningStateError(f"{str(state)!r} is corrupt: {exc}") from None
    if not isinstance(raw, dict) or raw.get("schema") != SCHEMA or "session" not in raw:
        raise LearningStateError(f"{str(state)!r} is not the state of an `ffc trial` campaign ({SCHEMA} with a "
                                 "session block)")
    config = config_from_json(raw["session"])
    for key, want in (expect or {}).items():
        have = config.fingerprint().get(key)
        if want is not None and have != want:
            raise TrialFolderError(f"{str(folder)!r} is a campaign from another spec or model: {key} is {have!r} "
                                   f"there but {want!r} was given")
    session = LearningSession.open(config, state)   # checks the fingerprint and the command's shape
    best = raw.get("best_command_m")
    camp = Campaign(folder, session, list(raw.get("trials", [])), raw.get("best_trial"),
                    None if best is None else np.asarray(best, dtype=float))
    if len(camp.trials) != session.trial or len(session.history) != session.trial:
        raise LearningStateError(f"{str(state)!r} is inconsistent: trial {session.trial} with "
                                 f"{len(camp.trials)} trial records and {len(session.history)} history entries")
    # every command file the state knows must match it; the current one is rewritten if missing (a crash
    # after the commit), never overwritten when it differs
    path = command_path(folder, session.trial)
    if path.exists():
        on_disk = _read_command(path)
        if on_disk.shape != session.command.shape or not np.array_equal(on_disk, session.command):
            raise TrialFolderError(f"{str(path)!r} differs from the command of trial {session.trial} in state.json: "
                                   "the folder was edited or mixed with another campaign")
    camp.write_derived()
    return camp


@dataclass(frozen=True)
class TrialResult:
    """One update: the trial's row, the alignment, the warnings, what happened to the command."""

    row: dict
    alignment: Alignment
    summary: TrialSummary
    next_trial: int
    warnings: tuple
    diverging: str = ""
    figures: tuple = ()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_record(path, *, time_column: str, position_column: str, scale: float, offset: float) -> Record:
    """The drive's record: time [s] and position = column x `scale` + `offset` [m]."""
    path = Path(path)
    try:
        cols = read_columns(path, [time_column, position_column])
    except CSVError as exc:
        raise RecordError(str(exc)) from None
    try:
        return Record(cols[time_column], cols[position_column] * scale + offset)
    except RecordError as exc:
        raise RecordError(f"{str(path)!r}: {exc}") from None


def update_campaign(camp: Campaign, measured, *, time_column: str = "time_s", position_column: str = PLANT_OUTPUT,
                    scale: float = 1.0, offset: float = 0.0, max_delay_s: float = DEFAULT_MAX_DELAY_S,
                    figures=None) -> TrialResult:
    """Align the record of the command just played, learn, and commit trial k + 1 (see the module docstring).

    `figures(camp, k, alignment, next_command, hold) -> list of paths` draws the trial's figures (before the
    commit). Nothing is written when anything fails before the commit.
    """
    s = camp.session
    k = s.trial
    measured = Path(measured)
    if not measured.is_file():
        raise RecordError(f"measured record {str(measured)!r} does not exist")
    digest = _sha256(measured)
    used = [t["trial"] for t in camp.trials if t.get("sha256") == digest]
    if used:
        raise RecordError(f"{str(measured)!r} is the record already used for trial {used[0]}; play "
                          f"{command_path(camp.folder, k).name} on the stage and give its record")
    record = read_record(measured, time_column=time_column, position_column=position_column, scale=scale,
                         offset=offset)
    c = s.config
    al = align(s.dmodel.continuous, s.command, s.dt, record, target=c.length_m, move_s=s.profile.duration_s,
               max_delay_s=max_delay_s)
    played = s.command.copy()
    summary = s.finish_trial(al.output)
    out = s.last_update
    warnings = list(out.warnings)
    # the divergence guard of ffcore.ilc.learn, across the campaign's trials
    norms = [h.error_norm_m for h in s.history]
    maxes = [h.max_abs_error_m for h in s.history]
    best = int(np.argmin(norms))
    growing = 0
    for j in range(1, len(norms)):
        if norms[j] > min(norms[:j]) * (1 + GROWTH_TOLERANCE) and maxes[j] >= maxes[j - 1]:
            growing += 1
        else:
            growing = 0
    diverging = ""
    if best == k:
        camp.best_trial, camp.best_command = k, played
    if growing >= PATIENCE and camp.best_command is not None and best != k:
        diverging = (f"trial {k} diverges: the error grew for {growing} trials in a row ({norms[best]:.3g} -> "
                     f"{norms[-1]:.3g} m, max |e| not falling); the next command is trial {camp.best_trial}'s, "
                     f"the best so far")
        s.command = camp.best_command.copy()
    row = {"trial": k, "settle_s": summary.settle_s, "max_abs_error_m": summary.max_abs_error_m,
           "rms_error_m": summary.rms_error_m, "delay_s": al.delay_s, "offset_m": al.offset_m,
           "holds": bool(summary.holds), "sha256": digest, "measured": str(measured),
           "residual_rms_m": al.residual_rms_m, "record_rate_hz": al.record_rate_hz,
           "needed_tail_s": summary.needed_tail_s, "final_value_m": out.final_value_m,
           "final_source": out.final_source}
    camp.trials.append(row)
    paths = []
    # the trial's own files first (a retry rewrites them), then the commit, then the files made from it
    write_columns(camp.folder / f"record_{k:03d}.csv", ["time_s", PLANT_OUTPUT, "reference_m"],
                  [np.arange(al.output.size) * s.dt, al.output,
                   np.concatenate([s.reference, np.full(max(0, al.output.size - s.samples), s.reference[-1])])
                   [:al.output.size]])
    if figures is not None:
        paths = list(figures(camp, k, al, played, out.hold))
    camp.commit()
    warnings.append(move_warning(out.peaks, c.length_m, what=f"command_{k + 1:03d}"))
    return TrialResult(row=row, alignment=al, summary=summary, next_trial=s.trial,
                       warnings=tuple(w for w in warnings if w), diverging=diverging, figures=tuple(paths))


def campaign_status(camp: Campaign) -> list[str]:
    """What the folder says, as lines."""
    s = camp.session
    lines = [f"campaign   {camp.folder} (model {s.config.model.name or 'unnamed'}, {s.config.length_m * 1e6:g} um "
             f"move, +-{s.config.epsilon_m * 1e6:g} um, law {s.config.update_law})",
             f"next       trial {s.trial}: play {command_path(camp.folder, s.trial).name}"]
    for r in camp.trials:
        st = "not settled" if r["settle_s"] is None else f"{r['settle_s'] * 1e3:.3f} ms"
        lines.append(f"trial {r['trial']:3d}  settle {st}{' (holds)' if r['holds'] else ''}, max |e| "
                     f"{r['max_abs_error_m'] * 1e6:.3f} um, delay {r['delay_s'] * 1e6:.2f} us, offset "
                     f"{r['offset_m'] * 1e6:.4g} um")
    return lines

