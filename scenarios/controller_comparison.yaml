# The paper's simulation comparison (§III-D, §IV-A, Fig. 4): the simulated subject and
# behaviour of high_low_error (64 cycles, high then low error, FES on the monoarticular hip
# and knee muscles), run with each of the four controllers. `hapc compare` runs them in
# parallel and normalises the metrics to HAPC = 1. `controller.variant` is what
# `hapc simulate` runs; `variants` is what `hapc compare` runs.
name: controller_comparison
description: >-
  EPC, FPC, HPC and HAPC on the same simulated patient (high then low error, 64 cycles).
subject: pilot
seed: 1
channels: [hip_flexor_r, hip_extensor_r, quadriceps_r, hamstrings_r,
           hip_flexor_l, hip_extensor_l, quadriceps_l, hamstrings_l]
variants: [HAPC, HPC, EPC, FPC]
controller:
  variant: HAPC
human:
  cycle_period_s: 1.1
  period_cv: 0.03
  amplitude_cv: 0.10
  kp_nm_per_rad: [200.0, 100.0]
  kd_nm_s_per_rad: [20.0, 10.0]
  strength_nm: [100.0, 60.0]
  behaviours:
    - name: high_error
      cycles: 32
      # Reduced knee flexion in swing and reduced hip flexion at the end of swing, with a
      # more compliant (80 % stiffness) patient who produces 90 % of the torque they need.
      deviations:
        - {joint: knee, phase: 0.74, width: 0.16, amplitude_deg: -12.0}
        - {joint: hip, phase: 0.90, width: 0.15, amplitude_deg: -5.0}
      stiffness_scale: 0.8
      feedforward_scale: 0.9
    - name: low_error
      cycles: 32
      deviations:
        - {joint: knee, phase: 0.74, width: 0.16, amplitude_deg: -3.0}
        - {joint: hip, phase: 0.90, width: 0.15, amplitude_deg: -1.5}
      stiffness_scale: 1.0
      feedforward_scale: 1.0
plant:  # continuous, one RK2 step per controller tick: within 2 % of the converged
  time_step_s: 0.0  # reference (README: accuracy and speed)
  integrator: runge_kutta2
  max_step_s: 0.01
