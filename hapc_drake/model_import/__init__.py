"""`hapc model import`: a user's (scaled) OpenSim model of the gait10dof18musc family as the
subject: read with OpenSim, written as the plant's SDFormat leg (+ the H3 links), the FES
muscles' file and a report (model.json)."""
