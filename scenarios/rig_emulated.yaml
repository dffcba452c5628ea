# The rig scenario with both devices emulated: the RehaMove3 emulator speaks ScienceMode 3
# over a real pseudo-terminal (the pyserial path runs), the Exo-H3 emulator sends its status
# frames on python-can's virtual bus every 10 ms, and its legs are the simulated subject below
# (plant, human, FES muscles): the emulated stimulator's pulses reach the simulated muscles.
# `hapc rig rig_emulated --duration 30` proves the whole rig path without hardware.
# Angles in degrees, torques in N·m, times in s, pulse widths in µs, currents in mA.
name: rig_emulated
description: >-
  The rig session with both devices emulated (hardware in the loop on the simulated walker).
subject: pilot
seed: 7
duration_s: 60.0
channels: [quadriceps_r, hamstrings_r, quadriceps_l, hamstrings_l]
controller:
  variant: HAPC
  stim_frequency_hz: 25.0
  exo_torque_limit_nm: 50.0
rig:
  stimulator:
    port: /dev/ttyUSB0       # the RehaMove3's FTDI serial device
    current_ma: 25.0         # per pulse phase (the paper's rig)
    current_cap_ma: 40.0     # no file or flag may ask for more
    gap_us: 100              # inter-phase gap of the biphasic pulse
    ramp_s: 2.0              # pulse widths ramp in over this long
    channel_map: [0, 1, 2, 3]  # red, blue, black, white: quadriceps_r, hamstrings_r, ...
  exo:
    interface: pcan          # pcan (PEAK PCAN-USB), socketcan, or virtual
    channel: PCAN_USBBUS1
    stale_after_s: 0.030     # Technaid's own driver: nothing for 30 ms = link lost
    range_margin_deg: 5.0    # within this of a range stop only torque inwards passes
  emulate: [exo, stimulator]
  late_ticks_allowed: 100    # more late ticks (each within the devices' budgets) than this
  late_window_s: 10.0        # within this window stop the session (README: lateness)
  realtime: true             # real-time scheduling, memory locked, a CPU of its own: where allowed
# The simulated subject the emulated exoskeleton walks (used only with --emulate exo): a
# healthy walker, as in pilot_experiment.
human:
  cycle_period_s: 1.1
  period_cv: 0.05
  amplitude_cv: 0.25
  kp_nm_per_rad: [200.0, 100.0]
  kd_nm_s_per_rad: [20.0, 10.0]
  strength_nm: [100.0, 60.0]
  behaviours:
    - name: self_paced
      cycles: 100000
      deviations:
        - {joint: knee, phase: 0.74, width: 0.16, amplitude_deg: -5.0}
        - {joint: hip, phase: 0.90, width: 0.15, amplitude_deg: -1.5}
