"""The scenario file: which subject, which controller variant and settings, which channels,
how the simulated human behaves, and the plant's numerical settings (typed, validated)."""

import dataclasses as dc
from pathlib import Path

from hapc_drake.config.data_files import resolve_scenario, resolve_subject
from hapc_drake.config.subject import JOINTS, Subject, apply_overrides, load_subject
from hapc_drake.config.typed_yaml import Checker, load_typed
from hapc_drake.ports import LEGS

VARIANTS = ("HAPC", "HPC", "EPC", "FPC")


@dc.dataclass
class ControllerConfig:
    """HAPC settings (paper §II). Angles in degrees here (file edge), rad inside the code."""

    variant: str = "HAPC"
    rate_hz: float = 100.0
    r_db_deg: float = 2.0
    r_fesb0_deg: float = 6.0
    ilc_normaliser_deg: float = 2.0
    phi_f: float = 0.95
    phi_e: float = 0.95
    k0_nm_per_rad: float = 340.0
    gamma0: float = 1.0
    stance_fraction: float = 0.6
    stim_frequency_hz: float = 25.0
    exo_torque_limit_nm: float = 50.0
    path_tie_tolerance_deg: float = 0.25


@dc.dataclass
class Deviation:
    """A smooth bump added to the reference in the human's intended trajectory.

    `phase` is the bump's centre in the gait cycle [0, 1), `width` its half-width (cycle
    fraction), `amplitude_deg` its height (+ = more flexion than the reference).
    """

    joint: str = "knee"
    phase: float = 0.7
    width: float = 0.15
    amplitude_deg: float = -10.0


@dc.dataclass
class Behaviour:
    """One stretch of the human's behaviour, lasting `cycles` of their own gait cycles."""

    name: str = "behaviour"
    cycles: int = 32
    deviations: list[Deviation] = dc.field(default_factory=list)
    stiffness_scale: float = 1.0
    feedforward_scale: float = 1.0


@dc.dataclass
class HumanConfig:
    """The simulated subject's voluntary control: own cadence, compliant PD + feed-forward.

    Stiffness in N·m/rad, damping in N·m·s/rad, strength (torque cap) in N·m, per joint
    (hip, knee). `period_cv` and `amplitude_cv` are the cycle-to-cycle coefficients of variation.
    """

    cycle_period_s: float = 1.1
    period_cv: float = 0.03
    amplitude_cv: float = 0.10
    kp_nm_per_rad: list[float] = dc.field(default_factory=lambda: [120.0, 60.0])
    kd_nm_s_per_rad: list[float] = dc.field(default_factory=lambda: [8.0, 4.0])
    strength_nm: list[float] = dc.field(default_factory=lambda: [60.0, 40.0])
    behaviours: list[Behaviour] = dc.field(default_factory=list)


@dc.dataclass
class PlantConfig:
    """Numerical settings of the simulated plant."""

    time_step_s: float = 0.01
    discrete_solver: str = "sap"


@dc.dataclass
class StimulatorConfig:
    """The RehaMove3 (ScienceMode 3 low level over USB serial) and its pulses.

    `channel_map[i]` is the device channel (0 red, 1 blue, 2 black, 3 white) of the scenario's
    i-th channel (default: in order). Every scenario channel gets one biphasic,
    charge-balanced pulse (+I for the width, `gap_us` at 0 mA, −I for the width) at the
    controller's `stim_frequency_hz`; the width is the controller's, clamped to the subject's
    `pw_cap_us`. Stimulation ramps in over `ramp_s` after the start.
    """

    port: str = "/dev/ttyUSB0"
    current_ma: float = 25.0
    current_cap_ma: float = 40.0
    gap_us: int = 100
    ramp_s: float = 2.0
    channel_map: list[int] = dc.field(default_factory=list)


@dc.dataclass
class ExoConfig:
    """The Exo-H3 on its CAN bus (python-can interface and channel)."""

    interface: str = "pcan"
    channel: str = "PCAN_USBBUS1"
    stale_after_s: float = 0.030
    range_margin_deg: float = 5.0


@dc.dataclass
class RigConfig:
    """The rig session: its devices, which of them `hapc rig` emulates by default (`exo`,
    `stimulator`; an emulated exoskeleton's legs are the simulated subject of this scenario),
    and how many consecutive missed deadlines the watchdog tolerates (0: none)."""

    stimulator: StimulatorConfig = dc.field(default_factory=StimulatorConfig)
    exo: ExoConfig = dc.field(default_factory=ExoConfig)
    emulate: list[str] = dc.field(default_factory=list)
    deadline_misses_allowed: int = 0


@dc.dataclass
class Scenario:
    """A whole simulation or rig session description.

    `duration_s` (s) limits a run (default: all the human's cycles); `variants` are the
    controllers `hapc compare` runs (HAPC among them, the normalisation reference);
    `reported_changes_percent` are a paper's reported HPC → HAPC changes, shown beside ours.
    """

    name: str = "scenario"
    description: str = ""
    subject: str = "pilot"
    seed: int = 0
    duration_s: float | None = None
    channels: list[str] = dc.field(default_factory=list)
    variants: list[str] = dc.field(default_factory=list)
    reported_changes_percent: dict[str, float] = dc.field(default_factory=dict)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    human: HumanConfig = dc.field(default_factory=HumanConfig)
    plant: PlantConfig = dc.field(default_factory=PlantConfig)
    true_muscle_overrides: dict[str, dict[str, float]] = dc.field(default_factory=dict)
    rig: RigConfig = dc.field(default_factory=RigConfig)


@dc.dataclass
class LoadedScenario:
    """A validated scenario with its subject resolved, and the files they came from."""

    scenario: Scenario
    subject: Subject
    scenario_file: Path
    subject_file: Path

    @property
    def total_cycles(self) -> int:
        """Number of the human's gait cycles the run lasts."""
        return sum(b.cycles for b in self.scenario.human.behaviours)

    def true_muscle(self, channel: str):
        """The simulated subject's real muscle for a channel (estimate + scenario overrides)."""
        base = self.subject.muscles[channel]
        overrides = self.scenario.true_muscle_overrides.get(channel, {})
        where = f"true_muscle_overrides.{channel}"
        return apply_overrides(base, overrides, self.scenario_file, where)


def validate_scenario(s: Scenario, subject: Subject, file: Path) -> None:
    """Range checks naming the file, the field and what is allowed."""
    check = Checker(file)
    c = check.at("controller")
    c.one_of(s.controller, "variant", VARIANTS)
    c.in_range(s.controller, "rate_hz", 10.0, 1000.0)
    c.positive(s.controller, "r_db_deg", "r_fesb0_deg", "ilc_normaliser_deg", "k0_nm_per_rad")
    c.require(s.controller.r_fesb0_deg >= s.controller.r_db_deg, "r_fesb0_deg",
              f"≥ r_db_deg = {s.controller.r_db_deg} (FES acts before the robot)",
              s.controller.r_fesb0_deg)
    c.in_range(s.controller, "phi_f", 0.0, 1.0, right_open=True)
    c.in_range(s.controller, "phi_e", 0.0, 1.0, right_open=True)
    c.in_range(s.controller, "gamma0", 0.0, 1.0)
    c.in_range(s.controller, "stance_fraction", 0.05, 0.95)
    c.require(0 < s.controller.stim_frequency_hz < 100, "stim_frequency_hz",
              "in (0, 100) Hz (Riener's model holds below 100 Hz)", s.controller.stim_frequency_hz)
    c.in_range(s.controller, "exo_torque_limit_nm", 0.0, 50.0)
    c.in_range(s.controller, "path_tie_tolerance_deg", 0.0, 2.0)
    check.require(len(set(s.channels)) == len(s.channels), "channels", "without repeats")
    check.require(s.duration_s is None or s.duration_s > 0, "duration_s", "> 0 s or absent",
                  s.duration_s)
    for i, variant in enumerate(s.variants):
        check.require(variant in VARIANTS, f"variants[{i}]", f"one of {list(VARIANTS)}",
                      variant)
    check.require(not s.variants or ("HAPC" in s.variants and len(set(s.variants)) ==
                                     len(s.variants)), "variants",
                  "a list without repeats that includes HAPC (the reference = 1)", s.variants)
    for i, channel in enumerate(s.channels):
        check.require(channel in subject.muscles, f"channels[{i}]",
                      f"a muscle of the subject file: {sorted(subject.muscles)}", channel)
    for channel in s.true_muscle_overrides:
        check.require(channel in s.channels, f"true_muscle_overrides.{channel}",
                      f"one of the scenario's channels {s.channels}")
    quantities = ("exo", "stim", "error", "fatigue")
    for key in s.reported_changes_percent:
        parts = key.split(".")
        check.require(len(parts) in (2, 3) and parts[0] in JOINTS and parts[1] in quantities
                      and (len(parts) == 2 or parts[2] in LEGS),
                      f"reported_changes_percent.{key}",
                      f"a key <joint>.<quantity>[.<leg>] with joint in {list(JOINTS)}, quantity "
                      f"in {list(quantities)}, leg in {list(LEGS)}")
    h = check.at("human")
    h.positive(s.human, "cycle_period_s")
    h.in_range(s.human, "period_cv", 0.0, 0.3)
    h.in_range(s.human, "amplitude_cv", 0.0, 1.0)
    for name in ("kp_nm_per_rad", "kd_nm_s_per_rad", "strength_nm"):
        values = getattr(s.human, name)
        h.require(len(values) == 2 and min(values) >= 0, name, "two values >= 0: [hip, knee]",
                  values)
    h.require(len(s.human.behaviours) > 0, "behaviours", "a non-empty list")
    for i, b in enumerate(s.human.behaviours):
        bc = h.at(f"behaviours[{i}]")
        bc.require(b.cycles >= 1, "cycles", ">= 1", b.cycles)
        bc.in_range(b, "stiffness_scale", 0.0, 10.0)
        bc.in_range(b, "feedforward_scale", 0.0, 2.0)
        for j, d in enumerate(b.deviations):
            dcheck = bc.at(f"deviations[{j}]")
            dcheck.one_of(d, "joint", JOINTS)
            dcheck.in_range(d, "phase", 0.0, 1.0, right_open=True)
            dcheck.in_range(d, "width", 0.01, 0.5)
            dcheck.in_range(d, "amplitude_deg", -45.0, 45.0)
    p = check.at("plant")
    p.in_range(s.plant, "time_step_s", 1e-4, 1.0 / s.controller.rate_hz)
    p.one_of(s.plant, "discrete_solver", ("sap", "tamsi"))
    ratio = (1.0 / s.controller.rate_hz) / s.plant.time_step_s
    p.require(abs(ratio - round(ratio)) < 1e-9, "time_step_s",
              "an integer fraction of the controller period", s.plant.time_step_s)


EMULATED_DEVICES = ("exo", "stimulator")
RIG_CHANNELS = 4  # the RehaMove3's channels
RIG_MAX_CURRENT_MA = 130.0  # the RehaMove3's current source
CAN_INTERFACES = ("pcan", "socketcan", "virtual")


def validate_rig(s: Scenario, file: Path) -> None:
    """Range checks of the `rig` block; a rig session runs them before anything else (a
    simulation ignores the block, so its 8 simulated channels need no RehaMove3)."""
    r = Checker(file).at("rig")
    st = r.at("stimulator")
    st.require(bool(s.rig.stimulator.port), "port", "a serial device path, e.g. /dev/ttyUSB0")
    st.in_range(s.rig.stimulator, "current_cap_ma", 1.0, RIG_MAX_CURRENT_MA)
    st.require(0 < s.rig.stimulator.current_ma <= s.rig.stimulator.current_cap_ma,
               "current_ma", f"in (0, current_cap_ma = {s.rig.stimulator.current_cap_ma}] mA",
               s.rig.stimulator.current_ma)
    st.in_range(s.rig.stimulator, "gap_us", 0, 1000)
    st.in_range(s.rig.stimulator, "ramp_s", 0.0, 60.0)
    mapping = s.rig.stimulator.channel_map
    st.require(len(s.channels) <= RIG_CHANNELS, "channel_map",
               f"at most {RIG_CHANNELS} scenario channels on a RehaMove3", s.channels)
    st.require(not mapping or (len(mapping) == len(s.channels) and len(set(mapping)) ==
                               len(mapping) and all(0 <= c < RIG_CHANNELS for c in mapping)),
               "channel_map", f"one distinct device channel 0-{RIG_CHANNELS - 1} per scenario "
               f"channel ({len(s.channels)})", mapping)
    ex = r.at("exo")
    ex.one_of(s.rig.exo, "interface", CAN_INTERFACES)
    ex.require(bool(s.rig.exo.channel), "channel", "a CAN channel name, e.g. PCAN_USBBUS1")
    ex.in_range(s.rig.exo, "stale_after_s", 0.011, 0.5)
    ex.in_range(s.rig.exo, "range_margin_deg", 0.0, 30.0)
    for i, device in enumerate(s.rig.emulate):
        r.require(device in EMULATED_DEVICES, f"emulate[{i}]", f"one of {list(EMULATED_DEVICES)}",
                  device)
    r.in_range(s.rig, "deadline_misses_allowed", 0, 100)


def load_scenario(name_or_path: str, subject: str | None = None) -> LoadedScenario:
    """Resolve, read and validate a scenario and its subject, before anything runs.
    `subject` (a bundled name or a path from the working folder) replaces the scenario's."""
    file = resolve_scenario(name_or_path)
    scenario = load_typed(file, Scenario)
    subject_file = (resolve_subject(scenario.subject, relative_to=file) if subject is None
                    else resolve_subject(subject))
    subject = load_subject(subject_file)
    validate_scenario(scenario, subject, file)
    loaded = LoadedScenario(scenario, subject, file, subject_file)
    for channel in scenario.true_muscle_overrides:
        loaded.true_muscle(channel)  # validates the overrides now, not mid-run
    return loaded
