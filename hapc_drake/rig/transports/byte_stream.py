"""Byte streams for the stimulator: the FTDI serial port, a pty, and an in-memory pipe.

All three speak the same small :class:`ByteStream` protocol, so the RehaMove3 client and its
emulator run unchanged on the real port, on a pseudo-terminal (the real pyserial code path) and
in-memory. ``read`` returns ``b""`` on timeout and raises :class:`TransportError` once the stream
is closed or dead; nothing here raises anything else.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import threading
import time
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

RH3_BAUD = 3_000_000


class TransportError(Exception):
    """The byte stream could not be opened, or is closed, or failed."""


@runtime_checkable
class ByteStream(Protocol):
    """A bidirectional byte stream with a timed read."""

    def write(self, data: bytes) -> None:
        """Send all of ``data``; raises TransportError if the stream is closed or dead."""
        ...

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """Up to ``max_bytes`` that arrived, waiting at most ``timeout_s``; b"" on timeout."""
        ...

    def close(self) -> None:
        """Release the stream; idempotent."""
        ...


# --------------------------------------------------------------------------------------------
# Serial port (pyserial)


class SerialStream:
    """The RehaMove3's FTDI port: 3 Mbaud, 8N2, RTS/CTS; also works on a pty path."""

    def __init__(self, port: str, baudrate: int = RH3_BAUD, *, low_latency: bool = True) -> None:
        """Open ``port``; raise TransportError naming it when that fails."""
        import serial  # imported here so that the codec and pipe users need no pyserial

        self.port = port
        self._serial_exception = serial.SerialException
        settings = dict(bytesize=8, parity="N", stopbits=2, rtscts=True, timeout=0)
        try:
            self._serial = serial.Serial(port, baudrate, **settings)
        except (serial.SerialException, OSError, ValueError) as exc:
            if not os.path.exists(port):
                raise TransportError(f"cannot open serial port {port!r}: {exc}") from exc
            self._serial = self._open_plain(serial, port, exc)
        self.low_latency = low_latency and self._try_low_latency()

    @staticmethod
    def _open_plain(serial_module: ModuleType, port: str, first_error: Exception) -> Any:
        """Retry without baud/flow settings, for devices (e.g. a pty) that reject them."""
        try:
            return serial_module.Serial(port, timeout=0)
        except (serial_module.SerialException, OSError, ValueError) as exc:
            raise TransportError(f"cannot open serial port {port!r}: {first_error}") from exc

    def _try_low_latency(self) -> bool:
        """Ask the driver for low latency (FTDI: 1 ms timer); False where unsupported (pty)."""
        try:
            self._serial.set_low_latency_mode(True)
        except (AttributeError, ValueError, OSError, NotImplementedError):
            return False
        return True

    def write(self, data: bytes) -> None:
        """Send all of ``data``."""
        try:
            self._serial.write(data)
        except (self._serial_exception, OSError, TypeError) as exc:
            raise TransportError(f"write to {self.port!r} failed: {exc}") from exc

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """Up to ``max_bytes``, waiting at most ``timeout_s`` for the first byte."""
        try:
            if timeout_s > 0 and not self._serial.in_waiting:
                select.select([self._serial.fileno()], [], [], timeout_s)
            return self._serial.read(max_bytes)
        except (self._serial_exception, OSError, TypeError, ValueError) as exc:
            raise TransportError(f"read from {self.port!r} failed: {exc}") from exc

    def close(self) -> None:
        """Close the port."""
        with contextlib.suppress(Exception):
            self._serial.close()


# --------------------------------------------------------------------------------------------
# Raw file descriptor (the emulator's end of a pty)


class FdStream:
    """A raw file descriptor as a ByteStream, e.g. the master end of :func:`open_pty_pair`."""

    def __init__(self, fd: int, *, pty_master: bool = True) -> None:
        """Wrap ``fd`` (owned from now on: :meth:`close` closes it); made non-blocking."""
        os.set_blocking(fd, False)  # a full pty must not wedge the writer past close()
        self._fd = fd
        self._pty_master = pty_master
        self._closed = False

    def write(self, data: bytes) -> None:
        """Send all of ``data`` (waits while the pty buffer is full)."""
        view = memoryview(data)
        while view:
            if self._closed:
                raise TransportError("fd stream closed")
            try:
                view = view[os.write(self._fd, view) :]
            except BlockingIOError:
                select.select([], [self._fd], [], 0.01)
            except OSError as exc:
                raise TransportError(f"write to fd {self._fd} failed: {exc}") from exc

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """Up to ``max_bytes``; on a pty master with no slave open yet, waits and returns b""."""
        if self._closed:
            raise TransportError("fd stream closed")
        try:
            ready, _, _ = select.select([self._fd], [], [], max(timeout_s, 0.0))
            return os.read(self._fd, max_bytes) if ready else b""
        except BlockingIOError:
            return b""
        except OSError as exc:
            if self._pty_master and exc.errno == errno.EIO and not self._closed:
                time.sleep(max(timeout_s, 0.0))  # no slave end open (yet or any more)
                return b""
            raise TransportError(f"read from fd {self._fd} failed: {exc}") from exc
        except ValueError as exc:  # fd closed under us
            raise TransportError(f"read from fd {self._fd} failed: {exc}") from exc

    def close(self) -> None:
        """Close the descriptor."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(OSError):
                os.close(self._fd)


def open_pty_pair() -> tuple[int, str]:
    """A raw-mode pseudo-terminal: (master fd for the emulator, slave path for pyserial)."""
    import tty

    try:
        master_fd, slave_fd = os.openpty()
    except (AttributeError, OSError) as exc:
        raise TransportError(f"cannot open a pty: {exc}") from exc
    try:
        tty.setraw(slave_fd)
        tty.setraw(master_fd)
        slave_path = os.ttyname(slave_fd)
    except OSError as exc:
        os.close(master_fd)
        raise TransportError(f"cannot configure the pty: {exc}") from exc
    finally:
        os.close(slave_fd)
    return master_fd, slave_path


# --------------------------------------------------------------------------------------------
# In-memory pipe


class _PipeShared:
    """State shared by the two ends of a pipe: one lock, one buffer per direction."""

    def __init__(self) -> None:
        """Two empty buffers, both ends open."""
        self.cond = threading.Condition()
        self.buffers = (bytearray(), bytearray())
        self.closed = [False, False]


class PipeStream:
    """One end of an in-memory, thread-safe, bidirectional byte pipe (see :meth:`pair`)."""

    def __init__(self, shared: _PipeShared, side: int) -> None:
        """Use :meth:`pair` instead."""
        self._shared = shared
        self._side = side

    @classmethod
    def pair(cls) -> tuple[PipeStream, PipeStream]:
        """Two connected ends: what one writes the other reads."""
        shared = _PipeShared()
        return cls(shared, 0), cls(shared, 1)

    def write(self, data: bytes) -> None:
        """Append ``data`` to the other end's buffer."""
        s = self._shared
        with s.cond:
            if s.closed[self._side]:
                raise TransportError("pipe end closed")
            if s.closed[1 - self._side]:
                raise TransportError("pipe peer closed")
            s.buffers[1 - self._side].extend(data)
            s.cond.notify_all()

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """Bytes written by the other end; TransportError once either end is closed."""
        s = self._shared
        buf = s.buffers[self._side]
        with s.cond:
            if not buf and timeout_s > 0 and not any(s.closed):
                s.cond.wait_for(lambda: buf or any(s.closed), timeout_s)
            if s.closed[self._side]:
                raise TransportError("pipe end closed")
            if not buf and s.closed[1 - self._side]:
                raise TransportError("pipe peer closed")
            data = bytes(buf[:max_bytes])
            del buf[:max_bytes]
            return data

    def close(self) -> None:
        """Close this end; the other end's reads then raise TransportError."""
        s = self._shared
        with s.cond:
            s.closed[self._side] = True
            s.cond.notify_all()
