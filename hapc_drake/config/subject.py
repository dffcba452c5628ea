"""The subject file: anthropometrics and, per stimulation channel, the FES muscle model
(paper Table I) with the muscle of the multibody model it drives."""

import dataclasses as dc
import os
from pathlib import Path

from hapc_drake import ceilings
from hapc_drake.config.model_files import check_model_folder
from hapc_drake.config.model_folder import MODEL_FILES, model_folder_problem, warn_if_mass_differs
from hapc_drake.config.typed_yaml import (
    Checker,
    ConfigError,
    check_ranges,
    load_typed,
    ranged,
    short,
)

PW = ceilings.PULSE_WIDTH_US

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
    u_thr_us: float = ranged(100.0, 0.0, PW, "µs (the stimulation ceiling)")
    u_sat_us: float = ranged(700.0, 20.0, PW, "µs (the stimulation ceiling)")
    t_fat_s: float = ranged(57.01, 0.1, 3600.0, "s")
    t_rec_s: float = ranged(59.87, 0.1, 3600.0, "s")
    t_rise_s: float = ranged(0.2071, 0.005, 2.0, "s")
    t_fall_s: float = ranged(0.1370, 0.005, 2.0, "s")
    t_e_s: float = ranged(0.0, 0.0, 1.0, "s (0 makes the activation first order)")
    mu_min: float = ranged(0.07, 0.0, 1.0, high_open=True)
    beta: float = ranged(0.0747, 0.0, 1.0)
    recruitment: float = ranged(0.2, 0.0, 1.0)
    pw_cap_us: float = ranged(800.0, 0.0, PW, "µs (the stimulation ceiling)", low_open=True)


@dc.dataclass
class Reflex:
    """The walking patient's own feedback and strength, per kg of body mass, per joint [hip,
    knee]: a PD (kp, kd) on the joint state `delay_s` old (the reflex loop's latency), the
    muscles' intrinsic viscosity (`damping`, instantaneous: in the plant) and the torque cap
    (README: the walking patient)."""

    delay_s: float = ranged(0.03, 0.01, 0.2, "s")
    kp_nm_per_rad_kg: list[float] = ranged([4.0, 4.0], 0.0, 50.0, "N·m/(rad·kg)")
    kd_nm_s_per_rad_kg: list[float] = ranged([0.05, 0.05], 0.0, 5.0, "N·m·s/(rad·kg)")
    damping_nm_s_per_rad_kg: list[float] = ranged([0.03, 0.03], 0.0, 5.0, "N·m·s/(rad·kg)")
    strength_nm_per_kg: list[float] = ranged([3.5, 3.0], 0.1, 10.0, "N·m/kg")


@dc.dataclass
class Subject:
    """A subject: anthropometrics and the FES muscles by channel name (e.g. quadriceps_r).

    `model` is a folder `hapc model import` wrote (relative to the subject file; held
    absolute once loaded): the plant and the FES muscles' geometry then come from it as they
    are; empty, the bundled gait10dof18musc scaled by `height_m` and `mass_kg`.
    """

    name: str = "subject"
    sex: str = "unknown"
    age_years: float = ranged(0.0, 0.0, 120.0, "years (0: not known)")
    mass_kg: float = ranged(80.0, 20.0, 250.0, "kg")
    height_m: float = ranged(1.80, 1.0, 2.3, "m")
    model: str = ""
    reflex: Reflex = dc.field(default_factory=lambda: Reflex())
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
    check_ranges(m, check)
    check.require(m.u_sat_us > m.u_thr_us, "u_sat_us", f"> u_thr_us = {m.u_thr_us}", m.u_sat_us)
    check.require(m.pw_cap_us > m.u_thr_us, "pw_cap_us", f"> u_thr_us = {m.u_thr_us} µs",
                  m.pw_cap_us)


def validate_subject(subject: Subject, file: Path | str) -> Subject:
    """Range checks of the whole subject; returns it unchanged when valid."""
    check = Checker(file)
    check_ranges(subject, check)  # the anthropometrics and the reflex; each muscle below
    for name in ("kp_nm_per_rad_kg", "kd_nm_s_per_rad_kg", "damping_nm_s_per_rad_kg",
                 "strength_nm_per_kg"):
        check.at("reflex").require(len(getattr(subject.reflex, name)) == 2, name,
                                   "two values: [hip, knee]", getattr(subject.reflex, name))
    for channel, muscle in subject.muscles.items():
        check.require(
            "_" in channel and channel.rsplit("_", 1)[1] in SIDES,
            f"muscles.{channel}",
            "a channel name ending in _r or _l (e.g. quadriceps_r)",
        )
        validate_muscle(muscle, check.at(f"muscles.{channel}"))
    return subject


def load_subject(file: Path) -> Subject:
    """Read and validate a subject YAML file; its `model` folder, if any, is made absolute
    and checked, every file of it parsed and validated before anything runs (with a warning
    when mass_kg is more than 5 % from the model's)."""
    subject = validate_subject(load_typed(Path(file), Subject), file)
    if subject.model:
        folder = Path(os.path.abspath(Path(file).parent / subject.model))
        problem = model_folder_problem(folder)
        if problem is not None:
            raise ConfigError(file, "model", f"must be a folder `hapc model import` wrote, "
                              f"holding {', '.join(MODEL_FILES)} (got {short(subject.model)}: "
                              f"{folder} {problem})")
        try:
            check_model_folder(folder)
        except ConfigError as err:  # the model's file and field, and whose model it is
            raise ConfigError(err.file, err.field, f"{err.problem} (the model of {file})"
                              ) from None
        subject.model = str(folder)
        warn_if_mass_differs(subject.mass_kg, folder, file)
    return subject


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
