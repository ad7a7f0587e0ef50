"""``RemotePolicy``: a loop ``Policy`` whose every tick is answered by a policy server.

It stands where the network runner stands (``run_loop`` calls ``preprocess`` and ``infer``),
so a policy served from another process or machine is scored by the same loop, safety gate
and trials as xbg's own. A tick's reply must arrive within ``timeout_s`` (one 30 Hz period by
default); otherwise ``infer`` raises and the gate HOLDs that very tick. A server that is gone
is dialled again at most once per ``reconnect_every_s``; until then every tick HOLDs at once.
Nothing here blocks longer than ``timeout_s`` in a tick: replies are read by a thread, and a
request that cannot be sent in time drops the connection instead of waiting.
"""

from __future__ import annotations

import logging
import queue
import select
import socket
import threading
import time
from typing import Any

import numpy as np

from xbg.remote import protocol
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING

log = logging.getLogger(__name__)


class ServerUnavailable(ConnectionError):
    """No connection to the policy server (refused, closed, or waiting to dial again)."""


class RemotePolicy:
    """Loop policy served over ``xbg-policy-1`` (``xbg.remote.protocol``) at ``address``
    ("HOST:PORT"). ``server`` holds the server's hello after the first connection."""

    def __init__(self, address: str, spec: RobotSpec, *, timeout_s: float = 1 / 30, connect_timeout_s: float = 5.0,
                 reconnect_every_s: float = 1.0) -> None:  # fmt: skip
        self.address = address
        self.host, self.port = protocol.parse_address(address)
        self.spec = spec
        self.timeout_s, self.connect_timeout_s, self.reconnect_every_s = timeout_s, connect_timeout_s, reconnect_every_s
        self.name = f"server {address}"
        self.server: dict[str, Any] = {}
        self.counters = {"connects": 0, "timeouts": 0, "disconnects": 0, "stale_replies": 0}
        self._sock: socket.socket | None = None
        self._replies: queue.Queue[tuple[dict[str, Any], dict[str, np.ndarray]] | BaseException] = queue.Queue()
        self._seq = 0
        self._last_dial_s = -float("inf")

    # -- connection ------------------------------------------------------------------------------
    def connect(self) -> dict[str, Any]:
        """Dial the server and exchange hellos; returns the server's hello. Raises
        ServerUnavailable (nothing listens, wrong protocol) within ``connect_timeout_s``."""
        self.close()
        self._last_dial_s = time.monotonic()
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout_s)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            protocol.send(sock, {"type": "hello", "protocol": protocol.PROTOCOL, "robot": self.spec.name,
                                 "joint_names": list(self.spec.joint_names), "current_joints": list(self.spec.current_joints),
                                 "walk_names": list(self.spec.walk_names), "state_names": list(self.spec.state_names),
                                 "action_names": list(self.spec.target_names), "camera_hz": TIMING.camera_hz})  # fmt: skip
            hello, _ = protocol.receive(sock)
        except (OSError, protocol.ProtocolError) as exc:
            raise ServerUnavailable(f"no policy server at {self.address} ({exc})") from None
        if hello.get("type") != "hello" or hello.get("protocol") != protocol.PROTOCOL:
            sock.close()
            raise ServerUnavailable(f"{self.address} answered {hello.get('type')!r} / protocol {hello.get('protocol')!r}, "
                                    f"not a {protocol.PROTOCOL} hello")  # fmt: skip
        sock.settimeout(None)  # the reader thread blocks; sends use their own deadline
        self._sock, self._replies = sock, queue.Queue()
        threading.Thread(target=self._read_replies, args=(sock, self._replies), daemon=True, name="xbg-remote-reader").start()
        self.server = hello
        self.name = f"server {self.address}" + (f" ({hello['name']})" if hello.get("name") else "")
        self.counters["connects"] += 1
        return hello

    @staticmethod
    def _read_replies(sock: socket.socket, replies: queue.Queue[Any]) -> None:
        while True:
            try:
                replies.put(protocol.receive(sock))
            except BaseException as exc:  # closed, reset, malformed: the connection is over
                replies.put(exc)
                return

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            self._sock.close()
            self._sock = None

    def _drop(self, why: str) -> None:
        log.warning("policy server %s: %s; dropping the connection", self.address, why)
        self.counters["disconnects"] += 1
        self.close()

    def _connected(self) -> socket.socket:
        if self._sock is None:
            if time.monotonic() - self._last_dial_s < self.reconnect_every_s:
                raise ServerUnavailable(f"not connected to {self.address} (dialling again within {self.reconnect_every_s:g} s)")
            self.connect()
        assert self._sock is not None
        return self._sock

    # -- one request -----------------------------------------------------------------------------
    def _request(self, header: dict[str, Any], arrays: dict[str, np.ndarray] | None, timeout_s: float
                 ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:  # fmt: skip
        sock = self._connected()
        deadline = time.monotonic() + timeout_s
        self._seq += 1
        self._send_by(sock, protocol.encode({**header, "seq": self._seq}, arrays), deadline)
        while True:
            remaining = deadline - time.monotonic()
            try:
                reply = self._replies.get(timeout=max(remaining, 0.0))
            except queue.Empty:
                self.counters["timeouts"] += 1
                raise TimeoutError(f"policy server {self.address} did not answer within {timeout_s * 1e3:.0f} ms") from None
            if isinstance(reply, BaseException):
                self._drop(f"connection lost ({reply})")
                raise ServerUnavailable(f"policy server {self.address} closed the connection ({reply})")
            head, payload = reply
            if head.get("seq") != self._seq:  # the late answer to an earlier tick
                self.counters["stale_replies"] += 1
                continue
            if head.get("type") == "error":
                raise RuntimeError(f"policy server {self.address}: {head.get('message')}")
            return head, payload

    def _send_by(self, sock: socket.socket, frame: bytes, deadline: float) -> None:
        """Send all of ``frame`` before ``deadline``; a half-sent frame ends the connection."""
        view = memoryview(frame)
        while view:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([], [sock], [], remaining)[1]:
                self.counters["timeouts"] += 1
                self._drop("a request could not be sent in time (the server stopped reading)")
                raise TimeoutError(f"could not send to policy server {self.address} in time")
            try:
                view = view[sock.send(view, socket.MSG_DONTWAIT) :]
            except BlockingIOError:
                continue
            except OSError as exc:
                self._drop(f"send failed ({exc})")
                raise ServerUnavailable(f"policy server {self.address}: {exc}") from None

    # -- the loop's Policy -----------------------------------------------------------------------
    def reset(self) -> None:
        """A new trial: the server forgets what it saw. A server that cannot be reached is not
        an error here: the trial's ticks HOLD until it answers."""
        try:
            self._request({"type": "reset"}, None, self.connect_timeout_s)
        except (OSError, RuntimeError) as exc:
            log.warning("policy server %s: reset failed (%s)", self.address, exc)

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray | None:
        """The server's (24,) proposal for ``frame``, None while it has none; raises (so the gate
        HOLDs) when it is late, gone or sends a reply of another shape."""
        # the vectors go as the loop holds them (float64): a served network then computes on
        # exactly the inputs an in-process one would, and the evaluation is the same trial for trial
        arrays = {"rgb": frame.rgb, "depth_mm": frame.depth_mm, "joint_pos_rad": frame.joint_pos_rad,
                  "motor_current": frame.motor_current, "walk_goal": frame.walk_goal}  # fmt: skip
        _, reply = self._request({"type": "observe", "time_s": float(frame.time_s)}, arrays, self.timeout_s)
        if "action" not in reply:
            return None
        action = np.asarray(reply["action"], np.float64)
        if action.shape != (self.spec.target_dim,):
            raise protocol.ProtocolError(f"action of shape {action.shape}, expected ({self.spec.target_dim},)")
        return action  # non-finite values are the gate's to refuse, like any network output
