"""Results of a run: the 100 Hz log, the ticks and cycles tables, the paper's metrics, the
results folder and its figures."""
