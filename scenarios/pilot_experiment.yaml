# The paper's experimental protocol (§III-E, §IV-B, Figs. 5–6) re-created in simulation: the
# pilot walks self-paced for 10 minutes per controller, following the path with visual
# feedback; hybrid assistance at the knees (quadriceps and hamstrings of both legs, 25 Hz),
# exoskeleton only at the hips (their band is the dead band). `hapc compare` runs HAPC and HPC
# on the same walker (same seed) and reports the HPC → HAPC changes beside the paper's.
# Angles in degrees, torques in N·m, stiffness in N·m/rad, times in s.
name: pilot_experiment
description: >-
  10 minutes of self-paced walking of the healthy pilot with HAPC and with HPC, FES on the
  knee muscles only (paper §IV-B).
subject: pilot
seed: 7
duration_s: 600.0
channels: [quadriceps_r, hamstrings_r, quadriceps_l, hamstrings_l]
variants: [HAPC, HPC]
# The paper's reported HPC → HAPC changes (%), averaged over both legs unless a leg is named.
reported_changes_percent:
  hip.exo: -49.0
  hip.error: 10.0
  knee.exo: -58.0
  knee.stim: -16.0
  knee.error.left: 8.0
  knee.error.right: -8.0
  knee.fatigue: -37.0
controller:
  variant: HAPC
  stim_frequency_hz: 25.0
human:
  # A healthy walker in the exoskeleton: own cadence with more step-to-step variability than
  # the simulated patient, full strength, and a mild tendency to under-flex in swing
  # (5° less knee flexion in swing, 1.5° less hip flexion at its end).
  cycle_period_s: 1.1
  period_cv: 0.05
  amplitude_cv: 0.25
  kp_nm_per_rad: [200.0, 100.0]
  kd_nm_s_per_rad: [20.0, 10.0]
  strength_nm: [100.0, 60.0]
  behaviours:
    - name: self_paced
      cycles: 600  # more than 10 minutes; the run stops at duration_s
      deviations:
        - {joint: knee, phase: 0.74, width: 0.16, amplitude_deg: -5.0}
        - {joint: hip, phase: 0.90, width: 0.15, amplitude_deg: -1.5}
      stiffness_scale: 1.0
      feedforward_scale: 1.0
plant:  # continuous, one RK2 step per controller tick: within 2 % of the converged
  time_step_s: 0.0  # reference (README: accuracy and speed)
  integrator: runge_kutta2
  max_step_s: 0.01
