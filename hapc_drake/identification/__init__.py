"""Fatigue model identification (paper §III-C) without MATLAB: the isometric FES protocol's
schedule, reading and checking a recording of it, the forward model (activation dynamics +
Riener fatigue, force = F_max·a·μ), the bounded multi-start least-squares fit with
uncertainties and identifiability flags, synthetic recordings, writing the result into a
subject file, the fit figure and the `hapc protocol identify` / `hapc identify` commands."""
