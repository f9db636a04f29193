"""The host side of the emulated modules: one pseudo-terminal per node, polled by one thread.

A node's pty master is read and written here; its slave (``/dev/pts/N``, optionally behind
the symlink ``link_dir/NAME``) is what a host opens as the module's serial port. A master
without a host reports POLLHUP, so masters are probed every ``host_check_s`` until a host has
opened the slave. Frames parsed from the host go to ``on_frame``; frames for the host are
buffered (up to ``host_buffer_bytes``) while it does not read.

Not thread-safe on its own: the emulator calls it under its lock (except the poll itself).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import os
import select
import tty
from collections.abc import Callable, Iterable
from pathlib import Path

from uavmesh.radio.emulator.node import MeshNode
from uavmesh.radio.errors import EmulatorError
from uavmesh.radio.frames import encode_frame

__all__ = ["PtyHost"]

_log = logging.getLogger(__name__)

_READ_SIZE = 65536


class PtyHost:
    """Pseudo-terminals of the nodes, their poller and a pipe that wakes the poller."""

    def __init__(
        self, host_buffer_bytes: int, on_frame: Callable[[MeshNode, bytes], None]
    ) -> None:
        self.host_buffer_bytes = host_buffer_bytes
        self._on_frame = on_frame
        self._by_fd: dict[int, MeshNode] = {}
        self._dirty = True
        self._wake_r, self._wake_w = os.pipe()
        for fd in (self._wake_r, self._wake_w):
            os.set_blocking(fd, False)
        self._poll = select.poll()

    # -- ptys ---------------------------------------------------------------------------------
    def open(self, node: MeshNode, link_path: Path | None) -> None:
        """Give ``node`` a new pty (and the symlink ``link_path`` to it)."""
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise EmulatorError(f"cannot create a pseudo-terminal: {exc}") from exc
        try:
            tty.setraw(slave)  # no echo, no CR/LF or XON/XOFF processing, until a host sets its own
            device = os.ttyname(slave)
            os.set_blocking(master, False)
            fcntl.fcntl(master, fcntl.F_SETFD, fcntl.FD_CLOEXEC)
            if link_path is not None:
                os.symlink(device, link_path)
        except FileExistsError as exc:
            os.close(master)
            raise EmulatorError(f"refusing to overwrite existing file {link_path}") from exc
        except OSError as exc:
            os.close(master)
            raise EmulatorError(f"cannot set up a pseudo-terminal: {exc}") from exc
        finally:
            os.close(slave)
        node.master = master
        node.device = device
        node.link_path = link_path
        node.host_present = False
        node.outbuf.clear()
        self._by_fd[master] = node
        self.changed()

    def close(self, node: MeshNode) -> None:
        """Close ``node``'s pty and remove its symlink (if it still points there)."""
        if node.master is not None:
            self._by_fd.pop(node.master, None)
            with contextlib.suppress(OSError):
                os.close(node.master)
            node.master = None
        if node.link_path is not None:
            with contextlib.suppress(OSError):
                if os.readlink(node.link_path) == node.device:
                    os.unlink(node.link_path)
        node.host_present = False
        node.outbuf.clear()
        self.changed()

    def shutdown(self) -> None:
        """Close the wake pipe (after every node's pty is closed)."""
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    # -- polling ------------------------------------------------------------------------------
    def changed(self) -> None:
        """The set of ptys to poll changed: rebuild the poller and wake it."""
        self._dirty = True
        self.wake()

    def wake(self) -> None:
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"\0")

    def poller(self, nodes: Iterable[MeshNode]) -> select.poll:
        """The poller of every pty with a host (rebuilt when something changed)."""
        if self._dirty:
            poller = select.poll()
            poller.register(self._wake_r, select.POLLIN)
            for node in nodes:
                if node.master is not None and node.host_present:
                    poller.register(node.master, self._mask(node))
            self._poll = poller
            self._dirty = False
        return self._poll

    def handle_events(self, events: Iterable[tuple[int, int]]) -> None:
        """Read from and flush to the hosts ``events`` (of :meth:`poller`) are about."""
        for fd, mask in events:
            if fd == self._wake_r:
                with contextlib.suppress(OSError):
                    os.read(self._wake_r, 4096)
                continue
            node = self._by_fd.get(fd)
            if node is None or not node.host_present:
                continue
            if mask & (select.POLLIN | select.POLLHUP | select.POLLERR):
                self._read_host(node)
            if node.host_present and mask & select.POLLOUT:
                self._flush(node)

    @staticmethod
    def waiting_for_host(nodes: Iterable[MeshNode]) -> list[MeshNode]:
        return [n for n in nodes if n.master is not None and not n.host_present]

    def check_hosts(self, nodes: Iterable[MeshNode]) -> None:
        """A master without a host reports POLLHUP; once it stops, a host has opened the pty."""
        waiting = self.waiting_for_host(nodes)
        if not waiting:
            return
        probe = select.poll()
        for node in waiting:
            assert node.master is not None
            probe.register(node.master, select.POLLIN)
        hung = {fd for fd, mask in probe.poll(0) if mask & select.POLLHUP}
        for node in waiting:
            if node.master not in hung:
                node.host_present = True
                node.parser.reset()
                self._dirty = True
                _log.debug("host connected to %s", node.name)
                self._read_host(node)

    @staticmethod
    def _mask(node: MeshNode) -> int:
        return select.POLLIN | (select.POLLOUT if node.outbuf else 0)

    # -- I/O ------------------------------------------------------------------------------------
    def _host_gone(self, node: MeshNode) -> None:
        if node.host_present:
            _log.debug("host disconnected from %s", node.name)
        node.host_present = False
        node.outbuf.clear()
        node.parser.reset()
        self._dirty = True

    def _read_host(self, node: MeshNode) -> None:
        assert node.master is not None
        while True:
            try:
                data = os.read(node.master, _READ_SIZE)
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno == errno.EIO:
                    self._host_gone(node)
                    return
                raise
            if not data:
                self._host_gone(node)
                return
            for frame in node.parser.feed(data):
                node.counters.frames_in += 1
                try:
                    self._on_frame(node, frame)
                except Exception:
                    _log.exception("node %s: failed to handle frame %s", node.name, frame.hex())
            if len(data) < _READ_SIZE:
                return

    def write_frame(self, node: MeshNode, frame_data: bytes, api_mode: int | None = None) -> bool:
        """Send one frame to the node's host; False (and counted) if it had to be dropped."""
        if node.master is None or not node.host_present:
            node.counters.host_drops += 1
            return False
        raw = encode_frame(frame_data, api_mode or node.module.api_mode)
        if node.outbuf:
            if len(node.outbuf) + len(raw) > self.host_buffer_bytes:
                node.counters.host_drops += 1
                return False
            node.outbuf += raw
            node.counters.frames_out += 1
            return True
        try:
            written = os.write(node.master, raw)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            if exc.errno == errno.EIO:
                self._host_gone(node)
                node.counters.host_drops += 1
                return False
            raise
        node.counters.frames_out += 1
        if written < len(raw):
            node.outbuf += raw[written:]
            with contextlib.suppress(KeyError, ValueError):
                self._poll.modify(node.master, self._mask(node))
        return True

    def _flush(self, node: MeshNode) -> None:
        assert node.master is not None
        try:
            written = os.write(node.master, node.outbuf)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:
                self._host_gone(node)
                return
            raise
        del node.outbuf[:written]
        if not node.outbuf:
            with contextlib.suppress(KeyError, ValueError):
                self._poll.modify(node.master, self._mask(node))
