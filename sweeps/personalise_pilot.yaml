# Offline, model-based personalisation of the controller for the pilot subject (the authors'
# own 2022 approach): HAPC's learning rates, initial stiffness and FES band over a grid, in the
# pilot experiment's self-paced walk shortened to 2 minutes, two seeds. `hapc sweep
# personalise_pilot` picks the setting with the lowest cost sum normalised to the default
# setting (error + assistance + stimulation + fatigue, each / the default's) among those whose
# tracking error is no worse than the default's, and prints it as a scenario snippet.
# 3 × 3 × 2 × 2 settings × 2 seeds = 72 runs, about two minutes on two cores.
name: personalise_pilot
description: >-
  HAPC's phi_e, phi_f, K0 and r_fesb0 over a grid for the pilot subject walking (2 minutes,
  two seeds): the setting with the lowest normalised cost within the default's tracking error.
scenario: pilot_experiment
analysis: personalise
duration_s: 120
seeds: [7, 8]
variants: [HAPC]
grid:
  controller.phi_e: [0.9, 0.95, 0.98]
  controller.phi_f: [0.9, 0.95, 0.98]
  controller.k0_nm_per_rad: [200.0, 340.0]
  controller.r_fesb0_deg: [4.0, 6.0]
