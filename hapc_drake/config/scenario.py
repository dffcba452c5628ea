"""The scenario file: which subject, which controller variant and settings, which channels,
how the simulated human behaves, and the plant's numerical settings (typed, validated)."""

import dataclasses as dc
from pathlib import Path

from hapc_drake import ceilings
from hapc_drake.config.data_files import resolve_scenario, resolve_subject
from hapc_drake.config.limits import MAX_SIMULATED_S
from hapc_drake.config.subject import JOINTS, Subject, apply_overrides, load_subject
from hapc_drake.config.typed_yaml import Checker, check_ranges, load_typed, ranged
from hapc_drake.ports import LEGS

VARIANTS = ("HAPC", "HPC", "EPC", "FPC")
ACTIONS = ("extension", "flexion")
# The exo's readings of Δq̇_e: from the measured joint velocity (the reference point moving
# along the path with the joints' projection), or the sampled backward difference of Δq_e.
EXO_RATES = ("measured", "sampled_difference")


@dc.dataclass
class ControllerConfig:
    """HAPC settings (paper §II). Angles in degrees here (file edge), rad inside the code."""

    variant: str = "HAPC"
    rate_hz: float = ranged(100.0, 10.0, 1000.0, "Hz")
    r_db_deg: float = ranged(2.0, 0.1, 10.0, "deg")
    r_fesb0_deg: float = ranged(6.0, 0.1, 30.0, "deg")
    ilc_normaliser_deg: float = ranged(2.0, 0.1, 30.0, "deg")
    phi_f: float = ranged(0.95, 0.0, 1.0, high_open=True)
    phi_e: float = ranged(0.95, 0.0, 1.0, high_open=True)
    k0_nm_per_rad: float = ranged(340.0, 0.0, 5000.0, "N·m/rad", low_open=True)
    gamma0: float = ranged(1.0, 0.0, 1.0)
    stance_fraction: float = ranged(0.6, 0.05, 0.95)
    stim_frequency_hz: float = ranged(25.0, 1.0, 99.0, "Hz (Riener's model holds below 100 Hz)")
    exo_torque_limit_nm: float = ranged(50.0, 0.0, 50.0, "N·m (the H3's set-point limit)")
    path_tie_tolerance_deg: float = ranged(0.25, 0.0, 2.0, "deg")
    exo_rate: str = "sampled_difference"


@dc.dataclass
class Deviation:
    """A smooth bump added to the reference in the human's intended trajectory.

    `phase` is the bump's centre in the gait cycle [0, 1), `width` its half-width (cycle
    fraction), `amplitude_deg` its height (+ = more flexion than the reference).
    """

    joint: str = "knee"
    phase: float = ranged(0.7, 0.0, 1.0, high_open=True)
    width: float = ranged(0.15, 0.01, 0.5)
    amplitude_deg: float = ranged(-10.0, -45.0, 45.0, "deg")


@dc.dataclass
class Deficit:
    """A weakness of the walking patient: over a raised-cosine window of their gait phase
    (`phase` its centre, `width` its half-width, cycle fractions) the recorded torque of
    `action` (extension or flexion) at `joint` falls to `strength` of it at the centre."""

    joint: str = "knee"
    action: str = "extension"
    phase: float = ranged(0.2, 0.0, 1.0, high_open=True)
    width: float = ranged(0.15, 0.01, 0.5)
    strength: float = ranged(0.5, 0.0, 1.0, "(fraction of the recorded torque)")


@dc.dataclass
class Behaviour:
    """One stretch of the human's behaviour, lasting `cycles` of their own gait cycles: the
    intended trajectory's `deviations` from the path and, on the treadmill, the `deficits`
    of the recorded torques."""

    name: str = "behaviour"
    cycles: int = ranged(32, 1, 100_000, "cycles")
    deviations: list[Deviation] = dc.field(default_factory=list)
    deficits: list[Deficit] = dc.field(default_factory=list)
    stiffness_scale: float = ranged(1.0, 0.0, 10.0)
    feedforward_scale: float = ranged(1.0, 0.0, 2.0)


@dc.dataclass
class HumanConfig:
    """The simulated subject's voluntary control: own cadence, compliant PD + feed-forward.

    Stiffness in N·m/rad, damping in N·m·s/rad, strength (torque cap) in N·m, per joint
    (hip, knee). `period_cv` and `amplitude_cv` are the cycle-to-cycle coefficients of variation.
    """

    cycle_period_s: float = ranged(1.1, 0.6, 3.0, "s (a gait cycle)")
    period_cv: float = ranged(0.03, 0.0, 0.3)
    amplitude_cv: float = ranged(0.10, 0.0, 0.5)
    kp_nm_per_rad: list[float] = ranged([120.0, 60.0], 0.0, 2000.0, "N·m/rad")
    kd_nm_s_per_rad: list[float] = ranged([8.0, 4.0], 0.0, 200.0, "N·m·s/rad")
    strength_nm: list[float] = ranged([60.0, 40.0], 0.0, 300.0, "N·m")
    behaviours: list[Behaviour] = dc.field(default_factory=list)


INTEGRATORS = ("runge_kutta2", "runge_kutta3", "runge_kutta5")  # Drake's integration schemes
ERROR_CONTROLLED = ("runge_kutta3", "runge_kutta5")  # the others step at max_step_s
MIN_DISCRETE_STEP_S = 1e-4
DISCRETE_SOLVERS = ("sap", "lagged", "similar", "tamsi")  # Drake's discrete approximations
SAP_FAMILY = ("sap", "lagged", "similar")  # SAP's solver: implicit PD motors


@dc.dataclass
class PlantConfig:
    """Numerical settings of the simulated plant.

    time_step_s 0 (the default): a continuous plant, integrated between controller ticks by
    `integrator` (runge_kutta2 at fixed steps of `max_step_s`; the error-controlled ones to
    `accuracy`, never stepping over `max_step_s`), its joint limits held by the end stops
    (hapc_drake.body.joint_stops). time_step_s > 0: a discrete plant stepped by Drake's
    `discrete_solver`, which enforces the joint limits itself.
    """

    time_step_s: float = ranged(0.0, 0.0, 0.01, "s (0: continuous)")
    discrete_solver: str = "sap"
    integrator: str = "runge_kutta2"
    max_step_s: float = ranged(0.01, 1e-5, 0.01, "s")
    accuracy: float = ranged(1e-3, 1e-10, 0.1, "(relative; error-controlled integrators)")


@dc.dataclass
class TreadmillConfig:
    """Where the simulated patient walks (hapc_drake.body.treadmill).

    `suspended: true` (the default while the walking patient is under development) is the leg
    in the air: pelvis welded, no ground, ankles welded. `false` puts them on the treadmill:
    the pelvis rides on a vertical rail (fore-aft and pitch held, as by a treadmill
    exoskeleton's harness), the feet touch a moving belt through compliant point contact with
    Coulomb friction (the Hunt-Crossley dissipation applies with the lagged and similar
    solvers; SAP proper uses its own relaxation time), a constant-force harness carries
    `body_weight_support` of the subject's weight and the H3's, and the H3's ankles follow a
    gait-phase schedule.
    `belt_speed_m_s` null: the speed at which the subject's intended stance foot moves back
    at their mean cadence (their own walking speed on the belt); with `self_paced` (as the
    pilot's M-Gait) that is the start, and the belt then follows the patient: it slows while
    it drags the feet back and speeds up while they push it on (`self_paced_gain`).
    """

    suspended: bool = True
    body_weight_support: float = ranged(0.0, 0.0, 0.9, "(fraction of body weight)")
    belt_speed_m_s: float | None = ranged(None, 0.0, 3.0, "m/s")
    self_paced: bool = True
    self_paced_gain: float = ranged(3.0, 0.0, 20.0, "m/s² per body weight of push")
    friction: float = ranged(0.8, 0.1, 2.0, "(Coulomb coefficient, shoe on belt)")
    contact_stiffness_n_per_m: float = ranged(1e5, 1e3, 1e7, "N/m (per contact sphere)")
    contact_dissipation_s_per_m: float = ranged(2.0, 0.0, 50.0, "s/m (Hunt-Crossley)")
    ankle_kp_nm_per_rad: float = ranged(400.0, 0.0, 5000.0, "N·m/rad")
    ankle_kd_nm_s_per_rad: float = ranged(10.0, 0.0, 500.0, "N·m·s/rad")
    ankle_torque_limit_nm: float = ranged(150.0, 1.0, 500.0, "N·m")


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
    current_ma: float = ranged(25.0, 0.0, ceilings.CURRENT_MA, "mA (the current ceiling)",
                               low_open=True)
    current_cap_ma: float = ranged(40.0, 1.0, ceilings.CURRENT_MA, "mA (the current ceiling)")
    gap_us: int = ranged(100, 0, 1000, "µs")
    ramp_s: float = ranged(2.0, 0.0, 60.0, "s")
    channel_map: list[int] = ranged([], 0, 3, "(the RehaMove3's channels)")


@dc.dataclass
class ExoConfig:
    """The Exo-H3 on its CAN bus (python-can interface and channel)."""

    interface: str = "pcan"
    channel: str = "PCAN_USBBUS1"
    stale_after_s: float = ranged(0.030, 0.011, 0.5, "s")
    range_margin_deg: float = ranged(5.0, 0.0, 30.0, "deg")


@dc.dataclass
class RigConfig:
    """The rig session: its devices, which of them `hapc rig` emulates by default (`exo`,
    `stimulator`; an emulated exoskeleton's legs are the simulated subject of this scenario),
    and its lateness policy (hapc_drake.rig.lateness): a late tick rides through while the
    devices stay inside their budgets; more than `late_ticks_allowed` late ticks within
    `late_window_s` stop the session. `realtime`: run the loop under real-time scheduling, with
    its memory locked and on a CPU of its own, where the OS allows (hapc_drake.rig.realtime)."""

    stimulator: StimulatorConfig = dc.field(default_factory=StimulatorConfig)
    exo: ExoConfig = dc.field(default_factory=ExoConfig)
    emulate: list[str] = dc.field(default_factory=list)
    late_ticks_allowed: int = ranged(100, 0, 100000, "(late ticks per window)")
    late_window_s: float = ranged(10.0, 0.1, 3600.0, "s")
    realtime: bool = True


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
    seed: int = ranged(0, 0, 2**31 - 1)
    duration_s: float | None = ranged(None, 0.1, MAX_SIMULATED_S, "s")
    channels: list[str] = dc.field(default_factory=list)
    variants: list[str] = dc.field(default_factory=list)
    reported_changes_percent: dict[str, float] = dc.field(default_factory=dict)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    human: HumanConfig = dc.field(default_factory=HumanConfig)
    plant: PlantConfig = dc.field(default_factory=PlantConfig)
    treadmill: TreadmillConfig = dc.field(default_factory=TreadmillConfig)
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

    def check_simulated_duration(self, duration_s: float | None = None) -> None:
        """A simulation holds its logs in memory: refuse one longer than MAX_SIMULATED_S
        (`duration_s`, else the scenario's, else all the human's cycles at their mean
        period), naming the field, before anything runs. Rig sessions stream to disk."""
        s = self.scenario
        if duration_s is not None or s.duration_s is not None:
            return  # both are ranged to MAX_SIMULATED_S where they are read
        walked = self.total_cycles * s.human.cycle_period_s
        Checker(self.scenario_file).require(
            walked <= MAX_SIMULATED_S, "human.behaviours",
            f"at most {MAX_SIMULATED_S:g} s of walking to simulate (a run's logs are held in "
            f"memory; set duration_s to simulate part of it; got {walked:.0f} s: cycles × "
            "cycle_period_s)")

    def true_muscle(self, channel: str):
        """The simulated subject's real muscle for a channel (estimate + scenario overrides)."""
        base = self.subject.muscles[channel]
        overrides = self.scenario.true_muscle_overrides.get(channel, {})
        where = f"true_muscle_overrides.{channel}"
        return apply_overrides(base, overrides, self.scenario_file, where)


def validate_scenario(s: Scenario, subject: Subject, file: Path) -> None:
    """Every field in its range (declared beside its default), then the checks across fields;
    each names the file, the field and what is allowed."""
    check = Checker(file)
    check_ranges(s, check)
    c = check.at("controller")
    c.one_of(s.controller, "variant", VARIANTS)
    c.one_of(s.controller, "exo_rate", EXO_RATES)
    c.require(s.controller.r_fesb0_deg >= s.controller.r_db_deg, "r_fesb0_deg",
              f"≥ r_db_deg = {s.controller.r_db_deg} (FES acts before the robot)",
              s.controller.r_fesb0_deg)
    check.require(len(s.channels) > 0, "channels",
                  "a non-empty list of stimulated muscles (HAPC puts FES before the robot)",
                  s.channels)
    check.require(len(set(s.channels)) == len(s.channels), "channels", "without repeats",
                  s.channels)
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
    for key, value in s.reported_changes_percent.items():
        parts = key.split(".")
        where = f"reported_changes_percent.{key}"
        check.require(len(parts) in (2, 3) and parts[0] in JOINTS and parts[1] in quantities
                      and (len(parts) == 2 or parts[2] in LEGS), where,
                      f"a key <joint>.<quantity>[.<leg>] with joint in {list(JOINTS)}, quantity "
                      f"in {list(quantities)}, leg in {list(LEGS)}")
        check.require(-100.0 <= value <= 1000.0, where, "a change in [-100, 1000] %", value)
    h = check.at("human")
    for name in ("kp_nm_per_rad", "kd_nm_s_per_rad", "strength_nm"):
        h.require(len(getattr(s.human, name)) == 2, name, "two values: [hip, knee]",
                  getattr(s.human, name))
    h.require(len(s.human.behaviours) > 0, "behaviours", "a non-empty list")
    for i, b in enumerate(s.human.behaviours):
        for j, d in enumerate(b.deviations):
            h.at(f"behaviours[{i}].deviations[{j}]").one_of(d, "joint", JOINTS)
        for j, d in enumerate(b.deficits):
            h.at(f"behaviours[{i}].deficits[{j}]").one_of(d, "joint", JOINTS)
            h.at(f"behaviours[{i}].deficits[{j}]").one_of(d, "action", ACTIONS)
    p = check.at("plant")
    p.require(s.treadmill.suspended or s.plant.time_step_s > 0.0, "time_step_s",
              "> 0 on the treadmill (foot contact needs the discrete plant; 0, the continuous "
              "plant, is for treadmill.suspended: true)", s.plant.time_step_s)
    p.one_of(s.plant, "discrete_solver", DISCRETE_SOLVERS)
    p.require(s.treadmill.suspended or s.plant.discrete_solver in SAP_FAMILY, "discrete_solver",
              f"one of {list(SAP_FAMILY)} on the treadmill (its ankle and belt motors are "
              "SAP's implicit PD)", s.plant.discrete_solver)
    p.one_of(s.plant, "integrator", INTEGRATORS)
    tick_ms = 1e3 / s.controller.rate_hz
    p.require(s.plant.max_step_s <= 1e-3 * tick_ms + 1e-12, "max_step_s",
              f"at most the controller period ({tick_ms:g} ms)", s.plant.max_step_s)
    if s.plant.time_step_s != 0.0:
        ratio = 1e-3 * tick_ms / s.plant.time_step_s
        p.require(s.plant.time_step_s >= MIN_DISCRETE_STEP_S and abs(ratio - round(ratio)) < 1e-9
                  and round(ratio) >= 1, "time_step_s",
                  f"0 (continuous) or an integer fraction of the controller period ({tick_ms:g} "
                  f"ms) of at least {MIN_DISCRETE_STEP_S:g} s", s.plant.time_step_s)


EMULATED_DEVICES = ("exo", "stimulator")
RIG_CHANNELS = 4  # the RehaMove3's channels
CAN_INTERFACES = ("pcan", "socketcan", "virtual")


def validate_rig(s: Scenario, file: Path, subject: Subject | None = None) -> None:
    """The `rig` block's checks across fields (its ranges are checked with the scenario's); a
    rig session runs them before anything else (a simulation ignores the block, so its 8
    simulated channels need no RehaMove3). With the subject, the charge of the widest pulse
    the caps allow at `current_cap_ma` must stay within the charge ceiling."""
    r = Checker(file).at("rig")
    st = r.at("stimulator")
    stim = s.rig.stimulator
    st.require(bool(stim.port), "port", "a serial device path, e.g. /dev/ttyUSB0")
    st.require(stim.current_ma <= stim.current_cap_ma, "current_ma",
               f"in (0, current_cap_ma = {stim.current_cap_ma}] mA", stim.current_ma)
    if subject is not None and s.channels:
        widest = max(subject.muscles[c].pw_cap_us for c in s.channels)
        allowed = ceilings.widest_pulse_us(stim.current_cap_ma)
        st.require(widest <= allowed, "current_cap_ma",
                   f"at most {1000 * ceilings.CHARGE_PER_PHASE_UC / widest:g} mA with the "
                   f"subject's widest cap of {widest:g} µs (charge ceiling "
                   f"{ceilings.CHARGE_PER_PHASE_UC:g} µC per phase)", stim.current_cap_ma)
    mapping = stim.channel_map
    st.require(len(s.channels) <= RIG_CHANNELS, "channel_map",
               f"at most {RIG_CHANNELS} scenario channels on a RehaMove3", s.channels)
    st.require(not mapping or (len(mapping) == len(s.channels) and len(set(mapping)) ==
                               len(mapping)), "channel_map",
               f"one distinct device channel 0-{RIG_CHANNELS - 1} per scenario channel "
               f"({len(s.channels)})", mapping)
    ex = r.at("exo")
    ex.one_of(s.rig.exo, "interface", CAN_INTERFACES)
    ex.require(bool(s.rig.exo.channel), "channel", "a CAN channel name, e.g. PCAN_USBBUS1")
    for i, device in enumerate(s.rig.emulate):
        r.require(device in EMULATED_DEVICES, f"emulate[{i}]", f"one of {list(EMULATED_DEVICES)}",
                  device)


def load_scenario(name_or_path: str, subject: str | None = None) -> LoadedScenario:
    """Resolve, read and validate a scenario and its subject, before anything runs.
    `subject` (a bundled name or a path from the working folder) replaces the scenario's."""
    file = resolve_scenario(name_or_path)
    scenario = load_typed(file, Scenario)
    subject_file = (resolve_subject(scenario.subject, relative_to=file) if subject is None
                    else resolve_subject(subject))
    subject = load_subject(subject_file)
    loaded = LoadedScenario(scenario, subject, file, subject_file)
    validate_loaded(loaded)
    return loaded


def validate_loaded(loaded: LoadedScenario) -> None:
    """The checks `load_scenario` makes, on a scenario however it was made (a sweep's case,
    an override, `dataclasses.replace`): the scenario against its subject, and the true muscles'
    overrides now rather than mid-run."""
    validate_scenario(loaded.scenario, loaded.subject, loaded.scenario_file)
    for channel in loaded.scenario.true_muscle_overrides:
        loaded.true_muscle(channel)
