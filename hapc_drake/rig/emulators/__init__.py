"""Protocol-faithful emulators of the rig devices (tests and `hapc rig --emulate`)."""
