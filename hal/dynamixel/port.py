"""dynamixel-sdk's PortHandler tuned for a control loop: reply timeouts sized for the adapter's
latency timer, one system call per burst of reply bytes, sleeping (not spinning) for replies, and
one system call per instruction packet.

The SDK still does all the framing and CRC: it asks `readPort(n)` for the next bytes of a status
packet. Stock pyserial answers each ask with select() + read(), and when nothing has arrived the SDK
asks again at once, burning the control thread's CPU (and, with an emulator on the same core, the
emulator's time) until the reply comes. Here each ask is served from a buffer that one `os.read`
filled with everything the port held, and an empty port is waited on in select() until bytes
arrive or the SDK's packet timeout ends. An instruction packet goes out with one `os.write` (stock
pyserial adds a select() per write and copies); select() waits only when the port's buffer is full.
"""

from __future__ import annotations

import errno
import os
import select

import serial
from dynamixel_sdk import PortHandler

READ_CHUNK_BYTES = 4096
MS_PER_S = 1000.0
WRITE_TIMEOUT_S = 0.1


class LowLatencyPortHandler(PortHandler):
    """PortHandler with latency-timer-sized reply timeouts and buffered, sleeping reads."""

    def __init__(self, port_name: str, latency_timer_ms: float):
        super().__init__(port_name)
        self.latency_timer_ms = latency_timer_ms
        self._rx = bytearray()

    def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK method name)
        """Timeout of a reply of `packet_length` bytes: wire time + 2 latency timers + 2 ms.

        The SDK assumes a 16 ms USB latency timer (34 ms per timeout, longer than a 30 Hz cycle);
        with the adapter set to 1 ms (see docs/hal.md) a missing reply costs ~4 ms, so a retry fits.
        """
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_timer_ms + 2.0

    def clearPort(self):  # noqa: N802 (SDK method name)
        """Discard unread bytes (the SDK calls this before every instruction): the buffer and the
        port's input queue, so a late reply to an earlier instruction is never taken for this one's."""
        self._rx.clear()
        self.ser.reset_input_buffer()
        super().clearPort()

    def closePort(self):  # noqa: N802 (SDK method name)
        """Close the port and drop buffered bytes."""
        self._rx.clear()
        super().closePort()

    def writePort(self, packet):  # noqa: N802 (SDK method name)
        """Write the whole packet; SerialException when the port takes nothing for WRITE_TIMEOUT_S."""
        data = bytes(packet)
        fd = self.ser.fd
        sent = 0
        while sent < len(data):
            try:
                sent += os.write(fd, data[sent:])
            except BlockingIOError:
                if not select.select([], [fd], [], WRITE_TIMEOUT_S)[1]:
                    raise serial.SerialException(f"write timed out after {WRITE_TIMEOUT_S} s") from None
            except OSError as exc:
                raise serial.SerialException(f"write failed: {exc}") from exc
        return sent

    def readPort(self, length):  # noqa: N802 (SDK method name)
        """Up to `length` received bytes; waits (sleeping) while none are buffered, until the packet timeout."""
        if len(self._rx) < length:
            self._fill(wait=len(self._rx) == 0)
        out = bytes(self._rx[:length])
        del self._rx[:length]
        return out

    def _fill(self, wait: bool) -> None:
        fd = self.ser.fd
        if not self._take(fd) and wait:
            left_s = (self.packet_timeout - self.getTimeSinceStart()) / MS_PER_S
            if left_s > 0 and select.select([fd], [], [], left_s)[0] and not self._take(fd):
                raise serial.SerialException("device reports readiness to read but returned no data "
                                             "(device disconnected or multiple access on port?)")

    def _take(self, fd: int) -> bool:
        """Append everything the port holds now; False when it held nothing."""
        try:
            chunk = os.read(fd, READ_CHUNK_BYTES)
        except BlockingIOError:
            return False
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EINTR):
                return False
            raise serial.SerialException(f"read failed: {exc}") from exc
        self._rx += chunk
        return bool(chunk)
