"""Byte streams and CAN buses the device clients talk over (real ports and test stand-ins)."""
