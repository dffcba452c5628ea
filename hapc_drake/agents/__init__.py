"""The controller's agents, one Drake LeafSystem each (PathTracker, GaitFSM, FesController,
ExoController, BandAdapter); each declares the layouts of its packed vectors beside it."""
