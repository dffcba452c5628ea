"""Results of a run: the ticks and cycles tables from the 100 Hz log (sim.run_log), the paper's
metrics, the results folder's files and its figures, and `hapc plot`, which redraws a run's
folder and those of the kinds the concerns above declare (results.folder_kinds)."""
