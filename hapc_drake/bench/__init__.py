"""`hapc bench`: the speed cases and the OpenSim peer."""
