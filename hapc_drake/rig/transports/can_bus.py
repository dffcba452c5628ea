"""Open a python-can bus for the Exo-H3 (1 Mbit/s, standard IDs), with one clear error type.

Supported ``interface`` names (python-can's own names):

* ``"pcan"`` — PEAK PCAN-USB, the real rig; ``channel`` like ``"PCAN_USBBUS1"``.
  Needs PEAK's PCAN-Basic library installed on the host.
* ``"socketcan"`` — Linux SocketCAN; ``channel`` like ``"can0"``. The bit rate is a
  property of the kernel interface (``ip link set can0 type can bitrate 1000000``), so
  ``bitrate`` is not passed for this interface.
* ``"virtual"`` — python-can's in-process bus for tests and emulation; ``channel`` is any
  name, shared by every bus opened on it in the same process (client and emulator).
"""

from __future__ import annotations

import can

SUPPORTED_INTERFACES: tuple[str, ...] = ("pcan", "socketcan", "virtual")
H3_BITRATE = 1_000_000


class CanTransportError(RuntimeError):
    """A CAN bus could not be opened or used; names the interface and channel involved."""

    def __init__(self, interface: str, channel: str, reason: str) -> None:
        """Build the message ``CAN <interface>:<channel>: <reason>``."""
        super().__init__(f"CAN {interface}:{channel}: {reason}")
        self.interface = interface
        self.channel = channel
        self.reason = reason


def open_bus(
    interface: str,
    channel: str,
    bitrate: int = H3_BITRATE,
    receive_own_messages: bool = False,
) -> can.BusABC:
    """Open a python-can bus on a supported interface; raise CanTransportError on any failure."""
    if interface not in SUPPORTED_INTERFACES:
        raise CanTransportError(
            interface, channel,
            f"unsupported interface {interface!r}; use one of {', '.join(SUPPORTED_INTERFACES)}",
        )
    kwargs: dict[str, object] = {"receive_own_messages": receive_own_messages}
    if interface != "socketcan":
        kwargs["bitrate"] = int(bitrate)
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except Exception as exc:  # python-can raises CanError, OSError, ImportError, ValueError …
        raise CanTransportError(
            interface, channel, f"cannot open bus: {type(exc).__name__}: {exc}"
        ) from exc
