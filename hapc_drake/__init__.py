"""hapc-drake: the hybrid adaptive path controller (HAPC) for patient–exoskeleton–FES gait
rehabilitation, as Drake diagrams that run in simulation and on the rig."""

__version__ = "0.1.0"
