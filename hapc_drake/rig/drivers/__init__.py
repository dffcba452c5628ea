"""The rig's Drake LeafSystems: one per device, with the simulated station's ports."""
