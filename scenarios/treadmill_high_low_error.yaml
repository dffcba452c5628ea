# The paper's simulation (§III-D, Fig. 3) with the walking patient on the treadmill (opt-in
# while it is under development; README: "The treadmill"): 32 cycles of a patient with weak
# knee extension in stance, weak knee flexion before swing and weak hip flexion in swing, then
# 32 with milder weakness, on a self-paced belt with 30 % body-weight support (as it stands
# the belt slows almost to rest under this patient: README). Angles in degrees, times in s.
name: treadmill_high_low_error
description: >-
  HAPC with a walking patient on the treadmill whose torque deficits ease after 32 of their own
  gait cycles (paper Fig. 3 on the treadmill).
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
    - name: high_error
      cycles: 32
      # the fraction of their torque of that action the patient can produce at the window's
      # centre (phase ± width, cycle fractions), and 80 % of their reflex stiffness
      deficits:
        - {joint: knee, action: extension, phase: 0.15, width: 0.15, strength: 0.3}
        - {joint: knee, action: flexion, phase: 0.5, width: 0.15, strength: 0.4}
        - {joint: hip, action: flexion, phase: 0.7, width: 0.15, strength: 0.5}
      stiffness_scale: 0.8
    - name: low_error
      cycles: 32
      deficits:
        - {joint: knee, action: extension, phase: 0.15, width: 0.15, strength: 0.8}
        - {joint: knee, action: flexion, phase: 0.5, width: 0.15, strength: 0.85}
        - {joint: hip, action: flexion, phase: 0.7, width: 0.15, strength: 0.9}
treadmill:
  suspended: false
  body_weight_support: 0.3
plant:  # foot contact needs the discrete plant; the lagged approximation of SAP's solver
  time_step_s: 0.01  # takes the contact's Hunt-Crossley dissipation
  discrete_solver: lagged
