# The high/low-error walker of `high_low_error` (paper Fig. 3) whose true muscles are not the
# ones in its subject file: an uncalibrated patient. The controller estimates activation and
# fatigue with the subject file's parameters (the pilot, Table I); the simulated muscles follow
# `true_muscle_overrides` below. Every parameter that `hapc identify` fits is given for every
# channel, so the truth does not depend on the subject file: rerun this scenario with an
# identified subject (`hapc simulate model_mismatch --subject FILE`, see the README) and only
# the controller's model changes. Angles in degrees, times in s, pulse widths in µs.
#
# How far off, and why (our reasoning from Table I's own spread; the paper reports one day):
# * fatigue 40 % faster (T_fat / 1.4): the same pilot's quadriceps tire in 57 s on the right and
#   36 s on the left (1.6×), so a model carried over from another limb or day is this far off;
# * μ_min 0.05 lower (deeper fatigue): Table I's μ_min spans 0.07–0.17 across muscles;
# * threshold and saturation 50 µs higher (the recruitment curve shifted): Table I's thresholds
#   differ by 100 µs between the two quadriceps, and electrode placement moves them by tens
#   of µs from one session to the next;
# * T_rec, T_rise, T_fall and T_e as in the subject file.
name: model_mismatch
description: >-
  The high/low-error walker of high_low_error with true muscles that differ from the subject
  file's (fatigue 40 % faster, mu_min 0.05 lower, thresholds 50 us higher): the controller's
  estimate and the truth part.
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
true_muscle_overrides:
  hip_flexor_r: &hip_true {u_thr_us: 250, u_sat_us: 662.5, t_fat_s: 36.07, t_rec_s: 74.97,
                           mu_min: 0.0775, t_rise_s: 0.1976, t_fall_s: 0.1632, t_e_s: 0.0155}
  hip_extensor_r: *hip_true
  hip_flexor_l: *hip_true
  hip_extensor_l: *hip_true
  quadriceps_r: {u_thr_us: 150, u_sat_us: 750, t_fat_s: 40.72, t_rec_s: 59.87, mu_min: 0.02,
                 t_rise_s: 0.2071, t_fall_s: 0.137, t_e_s: 0.0}
  hamstrings_r: {u_thr_us: 300, u_sat_us: 650, t_fat_s: 45.96, t_rec_s: 65.27, mu_min: 0.08,
                 t_rise_s: 0.244, t_fall_s: 0.0829, t_e_s: 0.06}
  quadriceps_l: {u_thr_us: 250, u_sat_us: 650, t_fat_s: 25.75, t_rec_s: 69.56, mu_min: 0.12,
                 t_rise_s: 0.1428, t_fall_s: 0.2533, t_e_s: 0.0}
  hamstrings_l: {u_thr_us: 300, u_sat_us: 600, t_fat_s: 31.84, t_rec_s: 105.19, mu_min: 0.09,
                 t_rise_s: 0.1963, t_fall_s: 0.1797, t_e_s: 0.002}
