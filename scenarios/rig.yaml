# The paper's rig (§III-E): a Hasomed RehaMove3 (ScienceMode 3 low level, USB serial) on the
# quadriceps and hamstrings of both legs, 25 Hz, 25 mA, and a Technaid Exo-H3 on a PEAK
# PCAN-USB at 1 Mbit/s. `hapc rig rig` drives the real devices; `hapc rig rig --emulate`
# (or --emulate exo / --emulate stimulator) swaps in the emulators. Edit the ports below.
# Angles in degrees, torques in N·m, times in s, pulse widths in µs, currents in mA.
name: rig
description: >-
  HAPC on the real rig: RehaMove3 on the knee muscles, Exo-H3 at hips and knees (paper §III-E).
subject: pilot
seed: 7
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
  emulate: []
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
