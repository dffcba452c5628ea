# Where do the paper's simulated findings (Fig. 4) hold? The four controllers on a grid of
# patients: the high-error behaviour's stiffness (how compliant the patient is) and its knee
# deviation in swing (how far the patient strays), three seeds each (step-to-step
# variability). `hapc sweep findings_robustness` reports, for each finding, the share of
# patients where it holds (findings.json) and maps the EPC/HAPC assistance ratio over the grid
# (findings.png). 9 patients × 3 seeds × 4 variants = 108 whole 64-cycle runs, about a minute
# and a half on two cores.
name: findings_robustness
description: >-
  HAPC, HPC, EPC and FPC over a grid of patients (stiffness and knee deviation of the
  high-error behaviour, three seeds): where each of the paper's simulated findings holds.
scenario: controller_comparison
analysis: findings
seeds: [1, 2, 3]
variants: [HAPC, HPC, EPC, FPC]
grid:
  human.behaviours[0].stiffness_scale: [0.6, 0.8, 1.0]
  human.behaviours[0].deviations[0].amplitude_deg: [-16.0, -12.0, -8.0]
