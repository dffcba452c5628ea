"""The subject file: anthropometrics and, per stimulation channel, the FES muscle model
(paper Table I) with the muscle of the multibody model it drives."""

import dataclasses as dc
from pathlib import Path

from hapc_drake.config.typed_yaml import Checker, ConfigError, load_typed

JOINTS = ("hip", "knee")
DIRECTIONS = ("flexor", "extensor")
SIDES = {"r": "right", "l": "left"}
MODEL_MUSCLES = ("iliopsoas", "glut_max", "vasti", "bifemsh")  # monoarticular, from gait1018


@dc.dataclass
class MuscleParams:
    """FES response of one stimulated muscle (Table I) and its mapping to the model.

    Pulse widths in µs, times in s. `recruitment` is the fraction of the model muscle's maximum
    isometric force that surface FES recruits at u_sat; `pw_cap_us` is the safety cap.
    """

    joint: str = "knee"
    direction: str = "extensor"
    model_muscle: str = "vasti"
    u_thr_us: float = 100.0
    u_sat_us: float = 700.0
    t_fat_s: float = 57.01
    t_rec_s: float = 59.87
    t_rise_s: float = 0.2071
    t_fall_s: float = 0.1370
    t_e_s: float = 0.0
    mu_min: float = 0.07
    beta: float = 0.0747
    recruitment: float = 0.2
    pw_cap_us: float = 800.0


@dc.dataclass
class Subject:
    """A subject: anthropometrics and the FES muscles by channel name (e.g. quadriceps_r)."""

    name: str = "subject"
    sex: str = "unknown"
    age_years: float = 0.0
    mass_kg: float = 80.0
    height_m: float = 1.80
    muscles: dict[str, MuscleParams] = dc.field(default_factory=dict)


def channel_side(channel: str) -> str:
    """'right' or 'left' from a channel name ending in _r / _l."""
    return SIDES[channel.rsplit("_", 1)[1]]


def channel_group(channel: str) -> str:
    """The channel name without its side suffix (quadriceps_r -> quadriceps)."""
    return channel.rsplit("_", 1)[0]


def validate_muscle(m: MuscleParams, check: Checker) -> None:
    """Range checks of one muscle entry; raises ConfigError naming the field."""
    check.one_of(m, "joint", JOINTS)
    check.one_of(m, "direction", DIRECTIONS)
    check.one_of(m, "model_muscle", MODEL_MUSCLES)
    check.in_range(m, "u_thr_us", 0.0, 16000.0)
    check.require(m.u_sat_us > m.u_thr_us, "u_sat_us", f"> u_thr_us = {m.u_thr_us}", m.u_sat_us)
    check.in_range(m, "u_sat_us", 20.0, 16000.0)
    check.positive(m, "t_fat_s", "t_rec_s", "t_rise_s", "t_fall_s")
    check.require(m.t_e_s >= 0.0, "t_e_s", ">= 0 (0 makes the activation first order)", m.t_e_s)
    check.in_range(m, "mu_min", 0.0, 1.0, right_open=True)
    check.in_range(m, "beta", 0.0, 1.0)
    check.in_range(m, "recruitment", 0.0, 1.0)
    check.require(
        m.u_thr_us < m.pw_cap_us <= 16000.0, "pw_cap_us", "in (u_thr_us, 16000] µs", m.pw_cap_us
    )


def validate_subject(subject: Subject, file: Path | str) -> Subject:
    """Range checks of the whole subject; returns it unchanged when valid."""
    check = Checker(file)
    check.in_range(subject, "mass_kg", 20.0, 250.0)
    check.in_range(subject, "height_m", 1.0, 2.3)
    for channel, muscle in subject.muscles.items():
        check.require(
            "_" in channel and channel.rsplit("_", 1)[1] in SIDES,
            f"muscles.{channel}",
            "a channel name ending in _r or _l (e.g. quadriceps_r)",
        )
        validate_muscle(muscle, check.at(f"muscles.{channel}"))
    return subject


def load_subject(file: Path) -> Subject:
    """Read and validate a subject YAML file."""
    subject = load_typed(Path(file), Subject)
    return validate_subject(subject, file)


def apply_overrides(base: MuscleParams, overrides: dict[str, float], file: Path | str,
                    where: str) -> MuscleParams:
    """A copy of `base` with numeric fields replaced (the simulated subject's true muscle)."""
    numeric = {f.name for f in dc.fields(MuscleParams) if f.type in ("float", float)}
    for key in overrides:
        if key not in numeric:
            raise ConfigError(file, f"{where}.{key}", f"unknown; allowed: {sorted(numeric)}")
    result = dc.replace(base, **overrides)
    validate_muscle(result, Checker(file, where))
    return result
