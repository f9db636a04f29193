"""XBee DigiMesh driver: :class:`XBeeTransport` over digi-xbee's ``DigiMeshDevice``.

Threads and who waits for whom:

* digi-xbee's packet listener reads the serial port. Our packet callback only resolves the
  future of a Transmit Status (0x8B) or queues a Receive Packet (0x90/0x91) — it never
  blocks on the send path.
* A dispatcher thread calls the receive callbacks, so a callback may call :meth:`send`
  (which waits for a Transmit Status the listener must still be free to read).
* A supervisor thread expires transmissions whose status never came, watches the port
  (hang-up, listener death, failed writes) and, when the port fails, fails the waiting
  transmissions with :class:`RadioUnavailableError` and reopens the port with exponential
  back-off. While the radio is down :meth:`send` raises at once instead of blocking.

Transmissions are sent as Transmit Request frames (0x10) with our own frame ids and matched
to their Transmit Status by id — digi-xbee's synchronous ``send_data`` is not used, because it
starts waiting only after writing the frame and can miss a fast status.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import random
import select
import threading
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from uavmesh.clock import Clock, SystemClock
from uavmesh.radio.address import BROADCAST, Address
from uavmesh.radio.errors import (
    AtCommandError,
    PayloadTooLargeError,
    RadioBusyError,
    RadioTimeoutError,
    RadioUnavailableError,
    TransportClosedError,
)
from uavmesh.radio.transport import DeliveryStatus, TransportBase

if TYPE_CHECKING:
    from digi.xbee.devices import DigiMeshDevice

    from uavmesh.radio.registry import TransportUrl

__all__ = ["XBeeTransport", "open_xbee_url"]

_log = logging.getLogger(__name__)

_MAX_FRAME_ID = 0xFF


@dataclass
class _Pending:
    future: Future[DeliveryStatus]
    deadline: float
    size: int


def _serial_port_class() -> type[Any]:
    """digi-xbee's serial port, extended to report a lost port, serialise writes and read
    a plain API frame in three reads instead of one per byte."""
    from digi.xbee.exception import TimeoutException
    from digi.xbee.models.atcomm import SpecialByte
    from digi.xbee.models.mode import OperatingMode
    from digi.xbee.serial import XBeeSerialPort
    from serial import SerialException

    class WatchedSerialPort(XBeeSerialPort):
        def __init__(
            self, baud: int, port: str, timeout: float, write_timeout: float, on_lost: Any
        ) -> None:
            super().__init__(baud, port, timeout=timeout)
            self.write_timeout = write_timeout
            self._on_lost = on_lost
            self._write_lock = threading.Lock()

        def write_frame(self, frame: bytearray) -> None:
            # Every writer (our sends, digi-xbee's AT commands) goes through here: one frame
            # at a time, never interleaved.
            with self._write_lock:
                super().write_frame(frame)

        def wait_for_frame(self, operating_mode: Any) -> Any:
            try:
                if operating_mode == OperatingMode.API_MODE:
                    return self._read_plain_frame()
                return super().wait_for_frame(operating_mode)
            except (SerialException, OSError) as exc:
                # digi-xbee would spin on a hung-up port; report it and idle until closed.
                self._on_lost(self, exc)
                time.sleep(0.05)
                return None

        def _read_plain_frame(self) -> bytearray | None:
            """The next frame (delimiter, length, data, checksum) as digi-xbee's
            ``wait_for_frame`` returns it, or None at a timeout or a stop request (the bytes
            read so far are dropped, as there). digi-xbee reads every byte with its own
            ``read(1)``: at the ground's few kB/s that held the GIL a fifth of a mission."""
            self._is_reading = True
            start = SpecialByte.HEADER_BYTE.value
            try:
                first = self.read_byte()
                while first != start:
                    if not self._is_reading:  # digi-xbee's stop request (quit_reading)
                        return None
                    first = self.read_byte()
                length = self.read_bytes(2)
                rest = self.read_bytes(int.from_bytes(length, "big") + 1)  # data, checksum
            except TimeoutException:
                return None
            return bytearray((first,)) + length + rest

    return WatchedSerialPort


class XBeeTransport(TransportBase):
    """A local XBee DigiMesh module on a serial port (implements :class:`Transport`).

    Opens the port on construction and reads the module's 64-bit address (``SH``/``SL``),
    node identifier (``NI``) and maximum payload (``NP``); raises
    :class:`RadioUnavailableError` if that fails. Later failures of the port are handled in
    the background (see the module docstring).
    """

    def __init__(
        self,
        port: str,
        baud: int = 9600,
        *,
        clock: Clock | None = None,
        status_timeout: float = 5.0,
        at_timeout: float = 2.0,
        write_timeout: float = 1.0,
        reconnect_min: float = 0.1,
        reconnect_max: float = 5.0,
        health_interval: float = 0.1,
    ) -> None:
        super().__init__()
        if status_timeout <= 0 or at_timeout <= 0 or write_timeout <= 0:
            raise ValueError("timeouts must be > 0")
        if not 0 < reconnect_min <= reconnect_max:
            raise ValueError("need 0 < reconnect_min <= reconnect_max")
        self.port = port
        self.baud = baud
        self.status_timeout = status_timeout
        self.at_timeout = at_timeout
        self.write_timeout = write_timeout
        self.reconnect_min = reconnect_min
        self.reconnect_max = reconnect_max
        self.health_interval = health_interval
        self._clock = clock if clock is not None else SystemClock()
        self._lock = threading.Lock()
        self._pending: dict[int, _Pending] = {}
        self._last_fid = 0
        self._device: DigiMeshDevice | None = None
        self._iface: Any = None
        self._connected = threading.Event()
        self._closed = False
        self._failure: str | None = None
        self._wake = threading.Event()
        self._rx: queue.SimpleQueue[tuple[Address, bytes, float] | None] = queue.SimpleQueue()
        self._jitter = random.Random()
        self.reconnects = 0
        self._address = Address(0)
        self._node_id = ""
        self._max_payload = 0
        self._connect(first=True)
        self._dispatcher = threading.Thread(
            target=self._dispatch_loop, name=f"xbee-rx-{port}", daemon=True
        )
        self._supervisor = threading.Thread(
            target=self._supervise, name=f"xbee-supervisor-{port}", daemon=True
        )
        self._dispatcher.start()
        self._supervisor.start()

    # -- properties -------------------------------------------------------------------------
    @property
    def address(self) -> Address:
        return self._address

    @property
    def max_payload(self) -> int:
        return self._max_payload

    @property
    def node_id(self) -> str:
        """The module's ``NI``."""
        return self._node_id

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def wait_connected(self, timeout: float | None = None) -> bool:
        """Block until the port is (re)connected; False on timeout."""
        return self._connected.wait(timeout)

    @property
    def device(self) -> DigiMeshDevice | None:
        """The current digi-xbee device (None while disconnected), for AT commands etc."""
        return self._device

    def at_command(self, command: str, value: bytes | None = None) -> bytes:
        """Query (``value`` None) or set a parameter of the local module, e.g. ``"DB"``.

        Raises :class:`AtCommandError` when the module rejects it, :class:`RadioTimeoutError`
        when it does not answer within ``at_timeout`` and :class:`RadioUnavailableError`
        while disconnected. Settings are applied at once (``AC``), not written (``WR``).
        """
        from digi.xbee.exception import (
            ATCommandException,
            OperationNotSupportedException,
            TimeoutException,
        )

        if len(command) != 2 or not command.isascii():
            raise ValueError(f"an AT command is two ASCII characters, got {command!r}")
        if self._closed:
            raise TransportClosedError("transport is closed", DeliveryStatus.CLOSED)
        device = self._device
        if device is None:
            raise RadioUnavailableError(
                f"XBee on {self.port} is not connected", DeliveryStatus.NOT_CONNECTED
            )
        try:
            if value is None:
                return bytes(device.get_parameter(command, apply=False))
            device.set_parameter(command, bytearray(value), apply=True)
            return b""
        except ATCommandException as exc:
            status = exc.status.code if getattr(exc, "status", None) is not None else None
            raise AtCommandError(f"AT{command} failed: {exc}", status) from exc
        except OperationNotSupportedException as exc:  # query of a write-only parameter
            raise AtCommandError(f"AT{command} returned no value: {exc}") from exc
        except TimeoutException as exc:
            raise RadioTimeoutError(
                f"AT{command}: no answer within {self.at_timeout:.3g} s", DeliveryStatus.TIMEOUT
            ) from exc
        except Exception as exc:
            self._report_failure(f"AT command failed: {exc}")
            raise RadioUnavailableError(
                f"AT{command} on {self.port} failed: {exc}", DeliveryStatus.NOT_CONNECTED
            ) from exc

    # -- sending ----------------------------------------------------------------------------
    def send(self, dest: int, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        future = self.send_async(dest, payload)
        wait = timeout if timeout is not None else self.status_timeout + 2 * self.health_interval
        try:
            return future.result(wait)
        except FutureTimeout:
            raise RadioTimeoutError(
                f"no transmit status within {wait:.3g} s", DeliveryStatus.TIMEOUT
            ) from None

    def broadcast(self, payload: bytes, *, timeout: float | None = None) -> DeliveryStatus:
        return self.send(BROADCAST, payload, timeout=timeout)

    def send_async(self, dest: int, payload: bytes) -> Future[DeliveryStatus]:
        from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
        from digi.xbee.packets.common import TransmitPacket

        payload = bytes(payload)
        dest_addr = Address(dest)
        if self._closed:
            raise TransportClosedError("transport is closed", DeliveryStatus.CLOSED)
        if len(payload) > self._max_payload:
            raise PayloadTooLargeError(len(payload), self._max_payload)
        future: Future[DeliveryStatus] = Future()
        with self._lock:
            device = self._device
            if device is None:
                future.set_exception(
                    RadioUnavailableError(
                        f"XBee on {self.port} is not connected", DeliveryStatus.NOT_CONNECTED
                    )
                )
                return future
            fid = self._allocate_frame_id()
            if fid is None:
                future.set_exception(
                    RadioBusyError(
                        f"{len(self._pending)} transmissions already await their status",
                        DeliveryStatus.RESOURCE_ERROR,
                    )
                )
                return future
            self._pending[fid] = _Pending(
                future, time.monotonic() + self.status_timeout, len(payload)
            )
        packet = TransmitPacket(
            fid,
            XBee64BitAddress(dest_addr.packed),
            XBee16BitAddress.UNKNOWN_ADDRESS,
            0,
            0,
            rf_data=payload,
        )
        try:
            device.send_packet(packet, sync=False)
        except Exception as exc:
            with self._lock:
                self._pending.pop(fid, None)
            error = RadioUnavailableError(
                f"writing to XBee on {self.port} failed: {exc}", DeliveryStatus.NOT_CONNECTED
            )
            error.__cause__ = exc
            self._fail(future, error)
            self._report_failure(f"write failed: {exc}")
        return future

    def _allocate_frame_id(self) -> int | None:
        if len(self._pending) >= _MAX_FRAME_ID:
            return None
        fid = self._last_fid
        while True:
            fid = fid % _MAX_FRAME_ID + 1
            if fid not in self._pending:
                self._last_fid = fid
                return fid

    @staticmethod
    def _fail(future: Future[DeliveryStatus], error: BaseException) -> None:
        with contextlib.suppress(Exception):
            future.set_exception(error)

    # -- receiving (digi-xbee listener thread) ----------------------------------------------
    def _on_packet(self, packet: Any) -> None:
        from digi.xbee.packets.common import (
            ExplicitRXIndicatorPacket,
            ReceivePacket,
            TransmitStatusPacket,
        )

        if isinstance(packet, TransmitStatusPacket):
            with self._lock:
                pending = self._pending.pop(packet.frame_id, None)
            if pending is None:
                return
            code = packet.transmit_status.code if packet.transmit_status is not None else 0xFF
            status = DeliveryStatus(code)
            if status is DeliveryStatus.PAYLOAD_TOO_LARGE:
                self._fail(pending.future, PayloadTooLargeError(pending.size, self._max_payload))
            else:
                with contextlib.suppress(Exception):
                    pending.future.set_result(status)
        elif isinstance(packet, ReceivePacket | ExplicitRXIndicatorPacket):
            rx_time = self._clock.now()
            source = Address(bytes(packet.x64bit_source_addr.address))
            self._rx.put((source, bytes(packet.rf_data or b""), rx_time))

    def _dispatch_loop(self) -> None:
        while True:
            item = self._rx.get()
            if item is None:
                return
            self._dispatch(*item)

    # -- connection management --------------------------------------------------------------
    def _connect(self, *, first: bool = False) -> None:
        from digi.xbee.devices import DigiMeshDevice

        iface = _serial_port_class()(
            self.baud, self.port, self.at_timeout, self.write_timeout, self._on_port_lost
        )
        device = DigiMeshDevice(comm_iface=iface, _sync_ops_timeout=self.at_timeout)
        try:
            device.open()
            np_ = int.from_bytes(bytes(device.get_parameter("NP")), "big")
            address = Address(bytes(device.get_64bit_addr().address))
            node_id = device.get_node_id() or ""
        except Exception as exc:
            with contextlib.suppress(Exception):
                device.close()
            raise RadioUnavailableError(
                f"cannot open XBee on {self.port} at {self.baud} baud: {exc}",
                DeliveryStatus.NOT_CONNECTED,
            ) from exc
        if not first and address != self._address:
            _log.warning("XBee on %s is now %s (was %s)", self.port, address, self._address)
        device.add_packet_received_callback(self._on_packet)
        with self._lock:
            self._address, self._node_id, self._max_payload = address, node_id, np_
            self._device, self._iface = device, iface
            self._failure = None
            self._connected.set()
        _log.info("XBee %s (%s) on %s, NP=%d", address, node_id, self.port, np_)

    def _on_port_lost(self, iface: Any, exc: BaseException) -> None:
        if iface is self._iface and not self._closed:
            self._report_failure(f"port lost: {exc}")

    def _report_failure(self, reason: str) -> None:
        with self._lock:
            if self._failure is None:
                self._failure = reason
        self._wake.set()

    def _healthy(self, device: DigiMeshDevice) -> str | None:
        """None if the port looks fine, else why not."""
        if self._failure is not None:
            return self._failure
        if not device.is_open():
            return "device closed"
        listener = getattr(device, "_packet_listener", None)
        if listener is not None and not listener.is_running():
            return "packet listener stopped"
        fd = getattr(self._iface, "fd", None)
        if fd is None:
            return "port closed"
        poller = select.poll()
        poller.register(fd, 0)
        for _, mask in poller.poll(0):
            if mask & (select.POLLHUP | select.POLLERR | select.POLLNVAL):
                return "port hung up"
        return None

    def _disconnect(self, reason: str) -> None:
        with self._lock:
            device, self._device, self._iface = self._device, None, None
            self._connected.clear()
            pending, self._pending = self._pending, {}
        _log.warning("XBee on %s lost (%s); reconnecting", self.port, reason)
        for item in pending.values():
            self._fail(
                item.future,
                RadioUnavailableError(
                    f"XBee on {self.port} disconnected ({reason})", DeliveryStatus.NOT_CONNECTED
                ),
            )
        if device is not None:
            with contextlib.suppress(Exception):
                device.close()

    def _expire(self) -> None:
        now = time.monotonic()
        with self._lock:
            expired = [fid for fid, p in self._pending.items() if p.deadline <= now]
            items = [self._pending.pop(fid) for fid in expired]
        for item in items:
            self._fail(
                item.future,
                RadioTimeoutError(
                    f"no transmit status within {self.status_timeout:.3g} s",
                    DeliveryStatus.TIMEOUT,
                ),
            )

    def _supervise(self) -> None:
        backoff = self.reconnect_min
        next_try = 0.0
        while not self._closed:
            wait = self.health_interval
            if self._device is None:
                wait = min(wait, max(0.0, next_try - time.monotonic()))
            self._wake.wait(wait)
            self._wake.clear()
            if self._closed:
                return
            self._expire()
            device = self._device
            if device is not None:
                reason = self._healthy(device)
                if reason is not None:
                    self._disconnect(reason)
                    backoff = self.reconnect_min
                    next_try = time.monotonic() + backoff
                continue
            if time.monotonic() < next_try:
                continue
            try:
                self._connect()
            except RadioUnavailableError as exc:
                _log.debug("%s", exc)
                backoff = min(backoff * 2, self.reconnect_max)
                next_try = time.monotonic() + backoff * (0.75 + 0.5 * self._jitter.random())
                continue
            if self._closed:  # closed while we were connecting
                self._disconnect("closed")
                return
            self.reconnects += 1
            backoff = self.reconnect_min

    # -- closing ----------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._wake.set()
        if self._supervisor is not threading.current_thread():
            self._supervisor.join(timeout=self.at_timeout * 12 + 5)
        with self._lock:
            device, self._device, self._iface = self._device, None, None
            self._connected.clear()
            pending, self._pending = self._pending, {}
        for item in pending.values():
            self._fail(item.future, TransportClosedError("transport closed", DeliveryStatus.CLOSED))
        if device is not None:
            with contextlib.suppress(Exception):
                device.close()
        self._rx.put(None)
        if self._dispatcher is not threading.current_thread():
            self._dispatcher.join(timeout=5.0)

    def __repr__(self) -> str:
        return f"XBeeTransport({self.port!r}, {self.baud}, address={self._address})"


def open_xbee_url(url: TransportUrl, **options: Any) -> XBeeTransport:
    """``xbee://PORT?baud=BAUD`` (baud 9600 by default): the module on serial port PORT."""
    url.check_params({"baud"})
    if not url.target:
        raise url.error("no serial port (xbee:///dev/ttyUSB0)")
    return XBeeTransport(url.target, url.int_param("baud", 9600), **options)
