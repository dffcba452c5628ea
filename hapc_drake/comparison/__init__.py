"""`hapc compare`: the controller variants run side by side, normalised tables and Fig. 4."""
