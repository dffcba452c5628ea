"""The subject's body: the sagittal leg + H3 model scaled to the subject (SDFormat →
MultibodyPlant). The simulation steps it; the controller takes its joint inertias (critical
damping) and the simulated patient its inverse dynamics from it. The Exo-H3's own facts (its
joint ranges and torque clamp, exo_h3) are here too, for the model, the simulation and the rig."""
