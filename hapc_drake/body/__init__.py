"""The subject's body: the sagittal leg + H3 model scaled to the subject (SDFormat →
MultibodyPlant). The simulation steps it; the controller takes its joint inertias (critical
damping) and the simulated patient its inverse dynamics from it."""
