"""The rig: the RehaMove3 stimulator and the Exo-H3 exoskeleton behind the station's ports.

codecs/      wire formats (ScienceMode 3 low level, Exo-H3 CAN frames); plain Python, no Drake
transports/  byte streams (pyserial, pty, in-memory pipe) and CAN buses (python-can)
devices/     one client per device on a transport (the python-can "interface" analogue)
emulators/   protocol-faithful stand-ins for both devices, for tests and `--emulate`
"""
