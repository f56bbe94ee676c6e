"""The board record: what separates the real loop from the design, in one file.

A :class:`BoardRecord` says which sensors the board reads (encoders of so many counts per
revolution per angle, or an IMU with its noise densities and gyro bias), the estimator of
the rates and its parameters, the controller rate, the measurement delay, the actuator's
limit, lag and command resolution (PWM steps). It is loaded from TOML (``tomllib``) or JSON,
by file name or by the name of a preset shipped with hsmc (``boards/*.toml``: ``ideal``,
``pendubot-2048``, ``stand-imu``; docs/hardware.md says where their numbers come from), and
every field is checked with a message naming the value and what is accepted.

The simulator's pipeline is :class:`hsmc.sim.imperfections.Imperfections`, built from the
record by :meth:`BoardRecord.imperfections`: the record holds the settings, the pipeline is
derived from them (noise standard deviations from densities and the bandwidth, the delay in
samples from seconds and the rate).

File layout (TOML; JSON the same as objects)::

    name = "pendubot-2048"
    description = "..."
    rate_hz = 1000.0          # controller rate [Hz]
    delay_s = 0.0             # measurement delay [s], a whole number of periods
    predictor = false         # carry the estimate over the delay on the model
    seed = 0                  # the noise streams' seed
    [sensors]
    kind = "encoder"          # "encoder", "imu" or "ideal"
    counts_per_rev = [2048, 2048]   # encoder: per angle (x1, x3)
    # imu: attitude_noise_density [rad/sqrt(Hz)], gyro_noise_density [rad/s/sqrt(Hz)],
    #      gyro_bias [rad/s], bandwidth_hz [Hz]
    [estimator]
    kind = "kalman"           # measured, difference, filtered, levant, kalman, luenberger
    q_torque = 0.05           # and the estimator's own parameters (sim.estimators)
    [actuator]
    u_max = 3.0               # limit [input unit]; absent: none
    tau = 0.0                 # first-order lag [s]
    pwm_steps = 255           # command resolution u_max / pwm_steps; absent: exact
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path

from .estimators import Estimator
from .imperfections import Imperfections

SENSORS = ("encoder", "imu", "ideal")
#: The resolution band of :attr:`BoardRecord.band`: encoder counts, IMU noise std, or (ideal
#: sensors) radians.
BAND_COUNTS, BAND_STD, IDEAL_BAND = 3, 3, 1e-3
_TOP = ("name", "description", "source", "rate_hz", "delay_s", "predictor", "seed")
_SENSOR_KEYS = {
    "encoder": ("kind", "counts_per_rev"),
    "imu": ("kind", "attitude_noise_density", "gyro_noise_density", "gyro_bias", "bandwidth_hz"),
    "ideal": ("kind",),
}
_ESTIMATOR_KEYS = tuple(f.name for f in fields(Estimator))
_ACTUATOR_KEYS = ("u_max", "tau", "pwm_steps", "torque_noise_std")


def presets() -> list[str]:
    """The names of the boards shipped with hsmc."""
    folder = resources.files("hsmc.sim") / "boards"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _number(where, v, *, positive=False, allow_zero=True) -> float:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    ok = ok and (v > 0 if positive else (v >= 0 if allow_zero else True))
    if not ok:
        what = "a positive finite number" if positive else "a finite number >= 0"
        raise ValueError(f"{where} must be {what}, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class BoardRecord:
    """A board (module docstring); build one with :func:`load` or from keyword values.

    Parameters
    ----------
    name, description, source : str
        What it is and where its numbers come from.
    rate_hz : float
        Controller rate [Hz], > 0.
    delay_s : float
        Measurement delay [s], >= 0, a whole number of controller periods.
    sensor : {"encoder", "imu", "ideal"}
    counts_per_rev : (int or None, int or None)
        Encoder counts per revolution of x1, x3 (``encoder``).
    attitude_noise_density, gyro_noise_density : float
        IMU noise densities [rad/sqrt(Hz)], [rad/s/sqrt(Hz)] (``imu``).
    gyro_bias : float
        Constant offset of both measured rates [rad/s] (``imu``).
    bandwidth_hz : float
        The IMU's low-pass bandwidth [Hz]: a sample's noise std is the density times
        ``sqrt(bandwidth_hz)``.
    estimator : Estimator
    u_max : float, optional
        Actuator limit [input unit]; told to the law as well as applied.
    tau : float
        Actuator lag [s].
    pwm_steps : int, optional
        Command resolution: ``u_max / pwm_steps``.
    torque_noise_std : float
        Noise added to the delivered input [input unit].
    predictor : bool
        Compensate the delay: the estimate carried over it on the controller's model with
        the inputs sent since (``Imperfections.predictor``), whatever the law.
    seed : int
    """

    name: str = "custom"
    description: str = ""
    source: str = ""
    rate_hz: float = 1000.0
    delay_s: float = 0.0
    sensor: str = "ideal"
    counts_per_rev: tuple = (None, None)
    attitude_noise_density: float = 0.0
    gyro_noise_density: float = 0.0
    gyro_bias: float = 0.0
    bandwidth_hz: float = 0.0
    estimator: Estimator = field(default_factory=Estimator)
    u_max: float | None = None
    tau: float = 0.0
    pwm_steps: int | None = None
    torque_noise_std: float = 0.0
    predictor: bool = False
    seed: int = 0

    def __post_init__(self):
        where = f"board {self.name!r}"
        for key in ("name", "description", "source"):
            if not isinstance(getattr(self, key), str):
                raise ValueError(f"{where}: {key} must be text, got {getattr(self, key)!r}")
        _number(f"{where}: rate_hz [Hz]", self.rate_hz, positive=True)
        _number(f"{where}: delay_s [s]", self.delay_s)
        if self.sensor not in SENSORS:
            raise ValueError(f"{where}: sensors.kind must be one of {SENSORS}, got {self.sensor!r}")
        if not isinstance(self.estimator, Estimator):
            raise ValueError(f"{where}: estimator must be an Estimator, got {self.estimator!r}")
        if self.sensor == "imu":
            for n in ("attitude_noise_density", "gyro_noise_density", "bandwidth_hz"):
                _number(f"{where}: sensors.{n}", getattr(self, n), positive=n == "bandwidth_hz")
            _number(f"{where}: sensors.gyro_bias [rad/s]", self.gyro_bias, allow_zero=False)
            if self.bandwidth_hz > 0.5 * self.rate_hz:
                raise ValueError(
                    f"{where}: sensors.bandwidth_hz = {self.bandwidth_hz:g} must not exceed "
                    f"half the controller rate ({0.5 * self.rate_hz:g} Hz)"
                )
        if self.u_max is not None:
            _number(f"{where}: actuator.u_max", self.u_max, positive=True)
        _number(f"{where}: actuator.tau [s]", self.tau)
        _number(f"{where}: actuator.torque_noise_std", self.torque_noise_std)
        n = self.delay_s * self.rate_hz
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ValueError(
                f"{where}: delay_s = {self.delay_s:g} s must be a whole number of controller "
                f"periods (1/{self.rate_hz:g} s)"
            )
        # Imperfections checks the counts, the PWM steps and the seed (with their values)
        try:
            self.imperfections()
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None

    @property
    def period(self) -> float:
        """The controller's sample time [s]."""
        return 1.0 / self.rate_hz

    @property
    def band(self) -> tuple[float, float]:
        """The angles' resolution band [rad] (x1, x3): ``BAND_COUNTS`` counts of an encoder,
        ``BAND_STD`` standard deviations of an IMU's attitude noise, ``IDEAL_BAND`` on the
        ideal board; what ``simulate(board=...)`` calls held (``band_rule`` says which)."""
        imp = self.imperfections()
        if self.sensor == "encoder":
            return tuple(float(BAND_COUNTS * q) if q > 0 else IDEAL_BAND for q in imp.quanta)
        if self.sensor == "imu":
            return (float(BAND_STD * imp.std[0]), float(BAND_STD * imp.std[2]))
        return (IDEAL_BAND, IDEAL_BAND)

    @property
    def band_rule(self) -> str:
        """How :attr:`band` was set, in words."""
        if self.sensor == "encoder":
            c = ", ".join(str(v) for v in self.counts_per_rev)
            return f"{BAND_COUNTS} counts of {c} counts/rev"
        if self.sensor == "imu":
            return f"{BAND_STD} standard deviations of the IMU's attitude noise"
        return f"{IDEAL_BAND:g} rad: exact sensors"

    def imperfections(self) -> Imperfections:
        """The simulator's pipeline for this board."""
        if self.sensor == "imu":
            bw = math.sqrt(self.bandwidth_hz)
            a, g = self.attitude_noise_density * bw, self.gyro_noise_density * bw
            std, bias = (a, g, a, g), (0.0, self.gyro_bias, 0.0, self.gyro_bias)
        else:
            std, bias = 0.0, 0.0
        counts = self.counts_per_rev if self.sensor == "encoder" else None
        return Imperfections(
            noise_std=std,
            counts_per_rev=counts,
            velocity=self.estimator,
            delay=int(round(self.delay_s * self.rate_hz)),
            u_max=self.u_max,
            tau=self.tau,
            seed=self.seed,
            torque_noise_std=self.torque_noise_std,
            bias=bias,
            pwm_steps=self.pwm_steps,
            predictor=self.predictor,
        )

    def describe(self) -> dict:
        """The record as the file's sections (what :func:`from_mapping` reads back)."""
        sensors: dict = {"kind": self.sensor}
        for key in _SENSOR_KEYS[self.sensor][1:]:
            v = getattr(self, key)
            sensors[key] = list(v) if isinstance(v, tuple) else v
        actuator = {"tau": self.tau, "torque_noise_std": self.torque_noise_std}
        if self.u_max is not None:
            actuator["u_max"] = self.u_max
        if self.pwm_steps is not None:
            actuator["pwm_steps"] = self.pwm_steps
        return {
            **{k: getattr(self, k) for k in _TOP},
            "sensors": sensors,
            "estimator": self.estimator.describe(),
            "actuator": actuator,
        }


def _section(data, name, accepted, where) -> dict:
    sec = data.get(name, {})
    if not isinstance(sec, dict):
        raise ValueError(f"{where}: [{name}] must be a table, got {sec!r}")
    unknown = sorted(set(sec) - set(accepted))
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {unknown} in [{name}]; accepted: {', '.join(accepted)}"
        )
    return sec


def from_mapping(data: dict, where: str = "board") -> BoardRecord:
    """A :class:`BoardRecord` from the file's sections (module docstring)."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: a board is a table of keys, got {type(data).__name__}")
    unknown = sorted(set(data) - set(_TOP) - {"sensors", "estimator", "actuator"})
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {unknown}; accepted: {', '.join(_TOP)} and the "
            "tables [sensors], [estimator], [actuator]"
        )
    sensors = data.get("sensors", {"kind": "ideal"})
    kind = sensors.get("kind", "ideal") if isinstance(sensors, dict) else None
    if kind not in SENSORS:
        raise ValueError(f"{where}: sensors.kind must be one of {SENSORS}, got {kind!r}")
    sensors = _section(data, "sensors", _SENSOR_KEYS[kind], where)
    est = dict(_section(data, "estimator", _ESTIMATOR_KEYS, where))
    for key in ("poles", "r"):
        if isinstance(est.get(key), list):
            est[key] = tuple(complex(v) if isinstance(v, str) else v for v in est[key])
    actuator = _section(data, "actuator", _ACTUATOR_KEYS, where)
    kw = {k: data[k] for k in _TOP if k in data}
    kw["sensor"] = kind
    for k, v in sensors.items():
        if k != "kind":
            kw[k] = tuple(v) if isinstance(v, list) else v
    if "counts_per_rev" in kw and not isinstance(kw["counts_per_rev"], tuple):
        kw["counts_per_rev"] = (kw["counts_per_rev"], kw["counts_per_rev"])
    try:
        kw["estimator"] = Estimator(**est)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: [estimator]: {e}") from None
    kw.update(actuator)
    return BoardRecord(**kw)


def load(spec) -> BoardRecord:
    """A board from a preset name (:func:`presets`), a ``.toml`` or ``.json`` file, or a
    :class:`BoardRecord` (returned as it is)."""
    if isinstance(spec, BoardRecord):
        return spec
    if not isinstance(spec, str | Path):
        raise ValueError(f"a board is a preset name or a file, got {spec!r}")
    name = str(spec)
    if name in presets():
        text = (resources.files("hsmc.sim") / "boards" / f"{name}.toml").read_text()
        return from_mapping(tomllib.loads(text), f"board preset {name!r}")
    path = Path(name)
    if not path.is_file():
        raise ValueError(f"board {name!r} is neither a preset ({', '.join(presets())}) nor a file")
    try:
        if path.suffix == ".json":
            data = json.loads(path.read_text())
        elif path.suffix == ".toml":
            data = tomllib.loads(path.read_text())
        else:
            raise ValueError(f"board file {name!r} must end in .toml or .json")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
        raise ValueError(
            f"board file {name!r} is not valid {path.suffix[1:].upper()}: {e}"
        ) from None
    return from_mapping(data, f"board file {name!r}")
