"""Wire formats of the rig devices: encoders and decoders only, no I/O and no Drake."""
