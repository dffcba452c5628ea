# The paper's simulation (§III-D, Fig. 3): HAPC on both legs, FES on the monoarticular hip
# and knee muscles, 64 gait cycles — 32 with a high-error human behaviour, then 32 with a
# low-error one. Angles in degrees, torques in N·m, stiffness in N·m/rad, times in s.
name: high_low_error
description: >-
  HAPC with a simulated patient whose behaviour switches from high to low tracking error
  after 32 of their own gait cycles (paper Fig. 3).
subject: pilot
seed: 1
channels: [hip_flexor_r, hip_extensor_r, quadriceps_r, hamstrings_r,
           hip_flexor_l, hip_extensor_l, quadriceps_l, hamstrings_l]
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
