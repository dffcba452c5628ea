# The walking patient on the treadmill (opt-in while it is under development; README: "The
# treadmill"): the pilot without deficits walks the reference path at full load with HAPC,
# FES on the monoarticular hip and knee muscles. Angles in degrees, times in s.
name: treadmill_walking
description: >-
  HAPC with a simulated patient walking on the treadmill at full load: the recorded person's
  torques, a delayed reflex, the H3's ankles on their schedule.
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
  behaviours:
    - name: healthy
      cycles: 32
treadmill:
  suspended: false
  body_weight_support: 0.0
plant:  # foot contact needs the discrete plant; the lagged approximation of SAP's solver
  time_step_s: 0.01  # takes the contact's Hunt-Crossley dissipation
  discrete_solver: lagged
