"""The simulated subject: the leg + exoskeleton plant, the simulated patient, their FES muscles,
the simulation station (`make_sim_station`) and the simulation run (`simulate`, returning its
100 Hz log, `run_log.RunLog`)."""
