"""The paper's specification, the trial constants and the FMU interface, defined once.

Everything a user can set about a move, and every name an FMU exchanges, is
one entry here; the command line (``ffc.common``, the sweep), the learning
session, the FMUs (pythonfmu slaves and the generated C plant) and the reports
read these tables instead of repeating the numbers and strings.

* :data:`SPEC`: the move (Wen and Potsaid's 500 um, 1 um, 2 m/s, 300 g at
  100 kHz) as :class:`Quantity` entries: SI name, flag, unit, metavar, default
  and the help text derived from them.
* :data:`LIMITS`: what the drive can play: the largest |command|, its slew and
  its acceleration (no limit by default), and :data:`LIMIT_MODES`, what a
  design or a learning update does with a command beyond them.
* :data:`TRIAL`: how a learning trial is laid out (the tail after the move,
  the hold of the correction after the reference rests, the jerk limit of the
  S-curve profile).
* :data:`PLANT_PARAMETERS`: unit and description of every parameter of the
  built-in stage (:class:`ffcore.plant.PlantParams`, same names).
* :data:`PLANT_VARIABLES` and :data:`CONTROLLER_VARIABLES`: the FMI variables
  of the plant FMUs and of the controller FMU.
* :data:`OPTIONS`: the command-line options several commands share (``--quiet``,
  ``--iterations``, ``--linear``, ...): one flag, one placeholder, one help text.

This module imports nothing heavy (no numpy): the command line builds its help
from it without loading the numerics.

Examples
--------
>>> from ffcore.spec import A_MAX_M_S2, SPEC_BY_NAME
>>> round(A_MAX_M_S2, 3)
2941.995
>>> SPEC_BY_NAME["length_m"].help
'move length [m] (default 500e-6)'
"""

from __future__ import annotations

from dataclasses import dataclass

from .units import STANDARD_GRAVITY

__all__ = [
    "Quantity", "Variable", "Spec", "SPEC", "SPEC_BY_NAME", "TRIAL", "TRIAL_BY_NAME",
    "LENGTH_M", "EPSILON_M", "V_MAX_M_S", "A_MAX_M_S2", "PAPER_PRINTED_A_MAX_M_S2", "SAMPLE_RATE_HZ",
    "J_MAX_M_S3", "TAIL_S", "HOLD_AFTER_REST_S", "ILC_ITERATIONS", "STANDARD_GRAVITY",
    "PLANT_PARAMETERS", "PLANT_INPUT", "PLANT_OUTPUT", "PLANT_VELOCITY", "PLANT_VARIABLES",
    "CONTROLLER_INPUT", "CONTROLLER_OUTPUT", "CONTROLLER_ERROR", "CONTROLLER_VARIABLES", "unit_text",
    "PROFILE_KINDS", "MOVE_PROFILES", "UPDATE_LAWS", "CONTROLLER_UPDATE_LAWS", "ILC_WEIGHT", "PLANT_LINEAR_PARAMETERS",
    "PLANT_FMU", "CONTROLLER_FMU", "NATIVE_PLANT_FMU", "NATIVE_CONTROLLER_FMU", "fmu_file_name", "HANKEL_SIZE",
    "BASIS_FAMILIES", "BASIS_DEFAULT", "BASIS_TAPS", "BASIS_WEIGHT", "BASIS_ESTIMATORS", "BASIS_MAX_FUNCTIONS", "BASIS_RANK_RTOL",
    "COULOMB_BAND_M_S", "COULOMB_TIME_CONSTANTS_S", "LMS_STEP", "CARRY_OVER_MOVES", "CARRY_OVER_TRAINING",
    "Option", "OPTIONS", "PLANT_LINEAR_SWITCH", "PLANT_MEASUREMENT_PARAMETERS", "MIN_MOVE_SAMPLES", "MAX_MOVE_SAMPLES",
    "LIMITS", "LIMITS_BY_NAME", "LIMIT_MODES", "FINAL_VALUE_MODES", "HOLD_FRACTION", "MOVE_WARNING_FACTOR",
    "HELD_COMMAND_WEIGHT",
]

# ---------------------------------------------------------------------------- the paper's numbers

#: move length [m] (the paper's 500 um)
LENGTH_M = 500e-6
#: settling band half-width [m] (1 um)
EPSILON_M = 1e-6
#: velocity limit [m/s] (2e6 um/s)
V_MAX_M_S = 2.0
#: acceleration limit [m/s^2]: 300 g
A_MAX_M_S2 = 300 * STANDARD_GRAVITY
#: the paper's printed "300 g = 3.43e9 um/s^2" [m/s^2] (3.43e9 um/s^2 is 350 g)
PAPER_PRINTED_A_MAX_M_S2 = 3430.0
#: controller sample rate [Hz] (the paper's 100 kHz)
SAMPLE_RATE_HZ = 100e3
#: jerk limit of the S-curve profile [m/s^3]
J_MAX_M_S3 = 1e8
#: a learning trial lasts the move plus this long [s]
TAIL_S = 10e-3
#: the learned correction is free during the move and this long after the reference rests, then held [s]
HOLD_AFTER_REST_S = 3e-3
#: learning trials after the initial one (``ffc learn``, ``ffc reproduce``)
ILC_ITERATIONS = 10
#: a move must span at least this many controller samples (its time-optimal duration times the sample
#: rate): fewer cannot represent the profile, and the settling time is then resolved to more than 10 %
MIN_MOVE_SAMPLES = 10
#: ... and at most this many (a 1 ms move at 100 MHz, 1000 x the paper's): beyond, trials take minutes to hours
MAX_MOVE_SAMPLES = 100_000
#: identification: Hankel rows = columns of ERA at most (:func:`ffcore.sysid.identify`)
HANKEL_SIZE = 400
#: learning update laws (:mod:`ffcore.ilc_methods`): Algorithm 1, the faster ones, and the corrective
#: filter learned on a basis of functions of the reference (:mod:`ffcore.basis_ilc`)
UPDATE_LAWS = ("gradient", "norm-optimal", "gauss-newton", "cg", "basis")
#: the laws a learning session (and so the controller FMUs) runs between trials: those whose state is
#: the command (and, for the basis law, its coefficients theta) alone
CONTROLLER_UPDATE_LAWS = ("gradient", "norm-optimal", "basis")
#: norm-optimal weight w on ||du||^2 (``ffc learn --weight``, the controller's ``ilc_weight``) [1]
ILC_WEIGHT = 0.01
#: families of basis functions of the learned corrective filter du = sum_i theta_i phi_i (:mod:`ffcore.basis`):
#: "derivatives" (position, velocity, acceleration, jerk and snap of y*, and Coulomb friction terms in the
#: sign of its velocity), "fir" (taps on y*), "command-fir" (taps on the feedforward command u*), "modes" (u*
#: through each of the model's pole pairs: the command that corrects a shift of that mode's frequency or damping)
BASIS_FAMILIES = ("derivatives", "fir", "command-fir", "modes")
#: the basis ``--method basis`` learns on by default
BASIS_DEFAULT = ("derivatives",)
#: taps of each FIR family (``--taps``); the preview (taps on future samples) defaults to (taps - 1) // 2
BASIS_TAPS = 3
#: weight of the basis law on the FIR families' scaled coefficient change (0: plain least squares; > 0 lets
#: FIR taps share directions with the derivative terms, at a price; ``--weight`` with ``--method basis``)
BASIS_WEIGHT = 0.0
#: how theta is estimated from a trial: least squares through the model, or instrumental variables
BASIS_ESTIMATORS = ("ls", "iv")
#: most basis functions the native controller holds (its fixed arrays; ffcore itself has no limit)
BASIS_MAX_FUNCTIONS = 64
#: a basis function whose model response lies within this fraction of its norm of the span of the ones
#: before it is redundant on the trial's data (refused, named)
BASIS_RANK_RTOL = 1e-9
#: velocity band of the Coulomb terms' regularised sign tanh(v / band) [m/s]
COULOMB_BAND_M_S = 1e-3
#: time constants of the low-passed Coulomb terms [s]: a friction force acts inside the servo loop, so its
#: effect on position is the sign filtered by the loop's disturbance response, which these span
COULOMB_TIME_CONSTANTS_S = (1e-4, 3e-4, 1e-3, 3e-3)
#: step of the filtered-reference LMS as a fraction of its stability bound's normalisation (bound: 2)
LMS_STEP = 0.1
#: the unseen moves of the carry-over experiment: (length [m], profile)
CARRY_OVER_MOVES = ((100e-6, "trapezoid"), (250e-6, "trapezoid"), (750e-6, "trapezoid"), (1000e-6, "trapezoid"),
                    (500e-6, "halfsine"), (500e-6, "scurve"))
#: the training moves of the carry-over's filters learned on several moves: the paper's 500 um trapezoid and two
#: lengths spread over the unseen moves' range (100-1000 um), none of them an unseen move (ffcore.basis_campaign)
CARRY_OVER_TRAINING = ((200e-6, "trapezoid"), (500e-6, "trapezoid"), (800e-6, "trapezoid"))
#: motion profile kinds (:func:`ffcore.trajectory.make_profile`); "custom" wraps a sampled record
PROFILE_KINDS = ("trapezoid", "halfsine", "scurve", "custom")
#: the time-optimal profiles a move can be planned with
MOVE_PROFILES = PROFILE_KINDS[:3]

#: what a design or an update does with a command beyond the drive's limits: refuse it (an error naming
#: the sample, the value and the limit) or project it onto the limits (with a warning)
LIMIT_MODES = ("refuse", "project")
#: where a learned command's final value comes from (ffcore.trial_update)
FINAL_VALUE_MODES = ("record", "model", "free")
#: a move "holds" when the slowest mode left in the record has decayed below this fraction of epsilon
HOLD_FRACTION = 0.1
#: weight on the command change when the basis law's base command is given its held tail
#: (:func:`ffcore.trial_update.held_command`) [1]: small against the output change it keeps (the solve is
#: nearly exact), > 0 so that it is well posed
HELD_COMMAND_WEIGHT = 1e-6
#: every command warns when its peak |u| exceeds this many times the move
MOVE_WARNING_FACTOR = 2.0

_UNIT_TEXT = {"m/s2": "m/s^2", "m/s3": "m/s^3"}


def unit_text(unit: str) -> str:
    """An FMI unit name (``"m/s2"``) as written in help and reports (``"m/s^2"``).

    >>> unit_text("m/s2"), unit_text("Hz")
    ('m/s^2', 'Hz')
    """
    return _UNIT_TEXT.get(unit, unit)


@dataclass(frozen=True)
class Quantity:
    """One setting of a move or a trial, SI units.

    Attributes
    ----------
    name : str
        SI name: the ``results.json`` key, the FMU parameter, the sweep-file key.
    flag : str
        Command-line flag.
    unit : str
        FMI unit (a key of :data:`ffcore.units.BASE_UNITS`).
    metavar : str
        Command-line placeholder.
    default : float or None
        None: not set (a limit the drive does not have).
    description : str
        Lower-case phrase ("move length").
    default_text : str
        How help shows the default.
    """

    name: str
    flag: str
    unit: str
    metavar: str
    default: float | None
    description: str
    default_text: str

    @property
    def help(self) -> str:
        """Command-line help: ``description [unit] (default ...)``."""
        return f"{self.description} [{unit_text(self.unit)}] (default {self.default_text})"

    @property
    def fmu_description(self) -> str:
        """FMU variable description: ``Description [unit]``."""
        return f"{self.description[0].upper()}{self.description[1:]} [{self.unit}]"


#: the move: length, band, limits, sample rate
SPEC = (
    Quantity("length_m", "--length", "m", "M", LENGTH_M, "move length", "500e-6"),
    Quantity("epsilon_m", "--epsilon", "m", "M", EPSILON_M, "settling band half-width", "1e-6"),
    Quantity("v_max_m_s", "--v-max", "m/s", "M_PER_S", V_MAX_M_S, "velocity limit", "2"),
    Quantity("a_max_m_s2", "--a-max", "m/s2", "M_PER_S2", A_MAX_M_S2, "acceleration limit",
             f"300 g = {A_MAX_M_S2:.7g}; the paper prints 3.43e9 um/s^2 = {PAPER_PRINTED_A_MAX_M_S2:g}"),
    Quantity("sample_rate_hz", "--sample-rate", "Hz", "HZ", SAMPLE_RATE_HZ, "controller sample rate", "100e3"),
)
SPEC_BY_NAME = {q.name: q for q in SPEC}

#: the drive's limits on the command (default: none); the help, the FMU parameters and the sweep read them
LIMITS = (
    Quantity("u_max_m", "--u-max", "m", "M", None, "largest |command| the drive accepts", "none"),
    Quantity("du_max_m_s", "--du-max", "m/s", "M_PER_S", None, "largest command slew |u_k - u_k-1| / dt", "none"),
    Quantity("d2u_max_m_s2", "--d2u-max", "m/s2", "M_PER_S2", None,
             "largest command acceleration |u_k - 2 u_k-1 + u_k-2| / dt^2", "none"),
)
LIMITS_BY_NAME = {q.name: q for q in LIMITS}

#: the trial: jerk limit of the S-curve, the tail after the move, the hold of the correction
TRIAL = (
    Quantity("j_max_m_s3", "--j-max", "m/s3", "M_PER_S3", J_MAX_M_S3, "jerk limit of the scurve profile", "1e8"),
    Quantity("tail_s", "--tail", "s", "S", TAIL_S, "trial length after the move", f"{TAIL_S:g}"),
    Quantity("hold_after_rest_s", "--hold-after-rest", "s", "S", HOLD_AFTER_REST_S,
             "correction held constant from this long after the reference rests", f"{HOLD_AFTER_REST_S:g}"),
)
TRIAL_BY_NAME = {q.name: q for q in TRIAL}


@dataclass(frozen=True)
class Spec:
    """The move specification, SI units (defaults: the paper's).

    >>> Spec().to_json()["v_max_m_s"]
    2.0
    """

    length_m: float = LENGTH_M
    epsilon_m: float = EPSILON_M
    v_max_m_s: float = V_MAX_M_S
    a_max_m_s2: float = A_MAX_M_S2
    sample_rate_hz: float = SAMPLE_RATE_HZ

    def to_json(self) -> dict:
        """The ``spec`` block of ``results.json`` (keys: :data:`SPEC` names)."""
        return {q.name: getattr(self, q.name) for q in SPEC}

    def check_sampling(self) -> None:
        """Refuse a sample rate that puts fewer than :data:`MIN_MOVE_SAMPLES` (or more than
        :data:`MAX_MOVE_SAMPLES`) samples on the time-optimal move (a 1 Hz controller for a 1 ms move).

        >>> Spec(sample_rate_hz=1.0).check_sampling()
        Traceback (most recent call last):
        ...
        ffcore.errors.ProfileError: sample rate 1 Hz puts 0.000825 samples on the 0.8245 ms move; expected at \
least 10 (a sample rate >= 12128 Hz) and at most 100000
        """
        from .trajectory import check_sampling  # numpy and scipy: loaded when a profile is made

        check_sampling(self.profile("trapezoid").duration_s, self.sample_rate_hz)

    def profile(self, kind: str = "trapezoid", *, j_max: float | None = None):
        """The time-optimal profile of this move (:func:`ffcore.trajectory.make_profile`)."""
        from .trajectory import (
            make_profile,  # numpy and scipy: loaded when a profile is made
        )

        return make_profile(kind, self.length_m, self.v_max_m_s, self.a_max_m_s2, j_max=j_max)


# ---------------------------------------------------------------------------- the FMU interface


@dataclass(frozen=True)
class Variable:
    """One FMI variable of ffcore's FMUs.

    Attributes
    ----------
    name : str
    type : {"Real", "Integer", "String", "Boolean"}
    causality : {"input", "output", "parameter"}
    unit : str or None
        A key of :data:`ffcore.units.BASE_UNITS` (Reals only).
    description : str
        The ``description`` attribute of the model description.
    start : float, int or str
    """

    name: str
    type: str
    causality: str
    unit: str | None
    description: str
    start: object = 0.0


#: unit (see :data:`ffcore.units.BASE_UNITS`; None for integers) and description of every
#: parameter of the built-in stage (:class:`ffcore.plant.PlantParams`, same names): the one
#: table the plant FMUs (pythonfmu and native) and the reports read
PLANT_PARAMETERS: dict[str, tuple[str | None, str]] = {
    "coulomb_n": ("N", "Coulomb friction force [N]"),
    "stribeck_n": ("N", "Static friction excess at zero velocity (stiction) [N]"),
    "stribeck_velocity_m_s": ("m/s", "Stribeck velocity [m/s]"),
    "viscous_n_s_m": ("N.s/m", "Viscous friction coefficient [N.s/m]"),
    "stick_velocity_m_s": ("m/s", "Velocity band of the regularised friction sign [m/s]"),
    "servo_stiffness_n_m": ("N/m", "Servo loop stiffness seen by a force on the stage [N/m]"),
    "servo_bandwidth_hz": ("Hz", "Natural frequency of the force-to-position path [Hz]"),
    "servo_damping": ("1", "Damping ratio of the force-to-position path [1]"),
    "mode_frequency_shift": ("1", "Relative shift of the 6.9 kHz mode's frequency [1]"),
    "mode_damping_scale": ("1", "Factor on the 6.9 kHz mode's damping ratio [1]"),
    "dc_gain_error": ("1", "Relative DC gain error [1]"),
    "input_delay_s": ("s", "Input delay [s]"),
    "quantization_m": ("m", "Encoder resolution, 0 = off [m]"),
    "noise_std_m": ("m", "Measurement noise standard deviation, 0 = off [m]"),
    "noise_seed": (None, "Seed of the measurement noise [1]"),
    "substep_s": ("s", "Friction sub-step [s]"),
}

#: the parameters that change the stage's linear part (the native FMU fixes them when its C is generated)
PLANT_LINEAR_PARAMETERS = ("mode_frequency_shift", "mode_damping_scale", "dc_gain_error")

#: model names (modelIdentifier, file stem) of ffcore's FMUs
PLANT_FMU = "StagePlant"
CONTROLLER_FMU = "ILCController"
NATIVE_PLANT_FMU = "StagePlantNative"
NATIVE_CONTROLLER_FMU = "ILCControllerNative"


def fmu_file_name(name: str, fmi_version: int = 2) -> str:
    """The file an FMU build is written to: ``<name>.fmu``, or ``<name>_fmi3.fmu`` for FMI 3.0.

    >>> fmu_file_name(NATIVE_CONTROLLER_FMU, 3)
    'ILCControllerNative_fmi3.fmu'
    """
    return f"{name}.fmu" if fmi_version == 2 else f"{name}_fmi3.fmu"

_MODEL_FILE = "Model file (ffcore.model/1 JSON); empty: the paper's stage shipped in resources"

#: the pythonfmu plant FMU's switch for "the identified model itself" (``ffc learn --linear`` in process)
PLANT_LINEAR_SWITCH = "linear"
#: the parameters that describe the measurement, not the stage: ``linear`` keeps them
PLANT_MEASUREMENT_PARAMETERS = ("quantization_m", "noise_std_m", "noise_seed")

#: the plant's command input and measured position output (StagePlant, StagePlantNative)
PLANT_INPUT = "command_m"
PLANT_OUTPUT = "position_m"
PLANT_VELOCITY = "velocity_m_s"

#: the plant FMUs' variables other than the PlantParams parameters
PLANT_VARIABLES = (
    Variable(PLANT_INPUT, "Real", "input", "m", "Position command [m]"),
    Variable(PLANT_OUTPUT, "Real", "output", "m", "Measured stage position [m]"),
    Variable(PLANT_VELOCITY, "Real", "output", "m/s", "Stage velocity [m/s]"),
    Variable("model_file", "String", "parameter", None, _MODEL_FILE, ""),
    Variable("trial", "Integer", "parameter", None, "Trial number (selects the measurement noise draw) [1]", 0),
    Variable(PLANT_LINEAR_SWITCH, "Boolean", "parameter", None,
             "The identified model itself: friction, mismatch and input delay off whatever their parameters say "
             "(quantization and noise still apply) [1]", False),
)

#: the controller's measured position input, command output and tracking error output
CONTROLLER_INPUT = "position_m"
CONTROLLER_OUTPUT = "command_m"
CONTROLLER_ERROR = "tracking_error_m"


def _spec_parameter(q: Quantity) -> Variable:
    return Variable(q.name, "Real", "parameter", q.unit, q.fmu_description, q.default)


#: the controller FMU's variables; the ``design`` parameter's description ends with the
#: registered designs (:func:`ffcore.designs.names`), added when the FMU is instantiated
CONTROLLER_VARIABLES = (
    Variable(CONTROLLER_INPUT, "Real", "input", "m", "Measured stage position [m]"),
    Variable(CONTROLLER_OUTPUT, "Real", "output", "m", "Position command to the stage [m]"),
    Variable("trial", "Integer", "output", None, "Number of the trial being played (0 = initial command) [1]", 0),
    Variable("trial_samples", "Integer", "output", None,
             "Samples in one trial (stop time = trial_samples * sample_period_s) [1]", 0),
    Variable(CONTROLLER_ERROR, "Real", "output", "m", "Tracking error y - y* at the last recorded sample [m]"),
    Variable("max_abs_error_m", "Real", "output", "m", "Largest |y - y*| so far in this trial [m]"),
    Variable("model_file", "String", "parameter", None, _MODEL_FILE, ""),
    Variable("profile_kind", "String", "parameter", None, "Motion profile: trapezoid, halfsine or scurve",
             "trapezoid"),
    _spec_parameter(SPEC_BY_NAME["length_m"]),
    _spec_parameter(SPEC_BY_NAME["v_max_m_s"]),
    _spec_parameter(SPEC_BY_NAME["a_max_m_s2"]),
    Variable("j_max_m_s3", "Real", "parameter", "m/s3", "Jerk limit for scurve, 0 = none [m/s3]", 0.0),
    _spec_parameter(SPEC_BY_NAME["epsilon_m"]),
    Variable("design", "String", "parameter", None, "Initial command: {designs} or zero", "aci"),
    Variable("reference", "String", "parameter", None,
             "Learning reference: model (y* = G u*) or shifted (y_des delayed)", "model"),
    Variable("reference_shift", "Integer", "parameter", None,
             "Delay of y_des for reference=shifted, -1 = the model's group delay [samples]", -1),
    Variable("ilc_alpha", "Real", "parameter", "1",
             "ILC step size, 0 = the safe default 2/(G(1)^2 + ||G||inf^2) [1]", 0.0),
    Variable("sample_period_s", "Real", "parameter", "s", "Controller sample period [s]", 1.0 / SAMPLE_RATE_HZ),
    _spec_parameter(TRIAL_BY_NAME["tail_s"]),
    _spec_parameter(TRIAL_BY_NAME["hold_after_rest_s"]),
    *(Variable(q.name, "Real", "parameter", q.unit, f"{q.fmu_description[:-len(q.unit) - 3]}, 0 = none [{q.unit}]",
               0.0) for q in LIMITS),
    Variable("limits", "String", "parameter", None,
             "Command beyond the limits: refuse (the trial fails, naming the sample) or project (onto the limits)",
             "refuse"),
    Variable("final_value", "String", "parameter", None,
             "Learned command's final value: record (a steady record's end, else the model), model (target / DC "
             "gain) or free (learned like the rest)", "record"),
    Variable("learning_state_file", "String", "parameter", None,
             "Learning-state file (ffcore.learning/1 JSON), created on the first trial; empty: none", ""),
    Variable("update_law", "String", "parameter", None,
             "Learning update between trials: gradient (Algorithm 1), norm-optimal, or basis (a corrective filter "
             "du = sum theta_i phi_i(y*) learned by least squares)", CONTROLLER_UPDATE_LAWS[0]),
    Variable("ilc_weight", "Real", "parameter", "1",
             "Norm-optimal weight w on ||du||^2 against ||e||^2 (update_law = norm-optimal) [1]", ILC_WEIGHT),
    Variable("basis", "String", "parameter", None,
             "Basis of update_law = basis: comma-separated families of derivatives, fir, command-fir, modes "
             "(modes: the Python controller only)",
             ",".join(BASIS_DEFAULT)),
    Variable("basis_taps", "Integer", "parameter", None, "Taps of each FIR family of the basis [1]", BASIS_TAPS),
    Variable("basis_preview", "Integer", "parameter", None,
             "Taps on future samples of each FIR family, -1 = (basis_taps - 1) / 2 [1]", -1),
    Variable("basis_estimator", "String", "parameter", None,
             "How theta is learned: ls (least squares through the model) or iv (instrumental variables)",
             BASIS_ESTIMATORS[0]),
    Variable("basis_weight", "Real", "parameter", "1",
             "Weight on the FIR families' scaled coefficient change against ||e||^2, 0 = plain least squares [1]",
             BASIS_WEIGHT),
)


# ---------------------------------------------------------------------------- shared command-line options


@dataclass(frozen=True)
class Option:
    """A command-line option several commands share: its flag, placeholder and help, once."""

    flag: str
    metavar: str | None
    help: str


#: flag -> Option; the commands and the sweep's case settings take their text from here
OPTIONS = {o.flag: o for o in (
    Option("--quiet", None, "no progress lines"),
    Option("--model", "FILE", "model file (ffcore.model/1 JSON); default: the paper's stage, Table I"),
    Option("--iterations", "N", f"learning trials after the initial one (default {ILC_ITERATIONS})"),
    Option("--alpha", "ALPHA", "ILC step size (default: 2 / (G(1)^2 + ||G||inf^2), monotone on the exact model)"),
    Option("--weight", "W", f"norm-optimal weight w on ||du||^2 (default {ILC_WEIGHT:g}; larger is slower and more "
                            "cautious)"),
    Option("--basis", "FAMILIES", f"the basis law's families, comma-separated, of {', '.join(BASIS_FAMILIES)} "
                                  f"(default {','.join(BASIS_DEFAULT)}: position to snap and Coulomb friction terms "
                                  "of y*)"),
    Option("--taps", "N", f"taps of each FIR family of the basis (default {BASIS_TAPS})"),
    Option("--preview", "P", "taps on future samples of each FIR family of the basis (default (taps - 1) / 2)"),
    Option("--estimator", None, "how the basis law learns theta: ls, least squares through the model (default); "
                                "iv, instrumental variables (the data's Jacobian, unbiased under measurement noise)"),
    Option("--basis-weight", "W", f"the basis law's weight on the FIR families' scaled coefficient change (default "
                                  f"{BASIS_WEIGHT:g}: plain least squares)"),
    Option("--profile", None, "motion profile (default trapezoid)"),
    Option("--reference", None, "learning reference: model (y* = G u*), shifted (y_des delayed) or auto (model "
                                "with a design, shifted from zero; default)"),
    Option("--linear", None, "the built-in stage is the identified model itself: no friction, no mismatch, no "
                             f"input delay (--plant-param still applies on top; the plant FMU's "
                             f"{PLANT_LINEAR_SWITCH}=true)"),
    Option("--controller", "CONTROLLER.fmu", f"{CONTROLLER_FMU} FMU (ffc build-fmus), either build"),
    Option("--plant-input", "NAME", f"the plant FMU's command input (default {PLANT_INPUT})"),
    Option("--plant-output", "NAME", f"the plant FMU's position output (default {PLANT_OUTPUT})"),
    Option("--limits", None, "a command beyond the drive's limits: refuse it (an error naming the sample, the value "
                             "and the limit; default) or project it onto them (with a warning; learning updates are "
                             "projected every trial)"),
    Option("--final-value", None, "the learned command's final value: where a steady record's end says (else where "
                                  "the model's DC gain puts the target; default record), always the model's, or free "
                                  "(learned like every other sample; the stage may creep after the trial)"),
)}
