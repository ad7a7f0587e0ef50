"""Serve a policy over ``xbg-policy-1``: one handler per connection, each on its own thread.

``serve(make_handler)`` is all a policy server needs; ``PolicyHandler`` serves any loop
``Policy`` (``xbg serve --policy P.json`` serves a policy file this way), and
``examples/lerobot_policy_server.py`` shows a LeRobot policy behind a ``Handler``.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from xbg.remote import protocol
from xbg.spec.control import RunnerFrame

log = logging.getLogger(__name__)


class Handler(Protocol):
    """What a policy server answers: ``hello`` (the client's layout -> ``name`` and an optional
    ``image_size``), ``reset`` (a new trial) and ``act`` (one tick's arrays, see the protocol
    -> (24,) action or None)."""

    def hello(self, client: dict[str, Any]) -> dict[str, Any]: ...

    def reset(self) -> None: ...

    def act(self, observation: dict[str, np.ndarray], time_s: float) -> np.ndarray | None: ...


class PolicyHandler:
    """A loop ``Policy`` (the network runner, a scripted policy) as a ``Handler``."""

    def __init__(self, policy: Any, *, image_size: int | None = None) -> None:
        self.policy, self.image_size = policy, image_size

    def hello(self, client: dict[str, Any]) -> dict[str, Any]:
        return {"name": getattr(self.policy, "name", type(self.policy).__name__),
                **({"image_size": self.image_size} if self.image_size else {})}  # fmt: skip

    def reset(self) -> None:
        self.policy.reset()

    def act(self, observation: dict[str, np.ndarray], time_s: float) -> np.ndarray | None:
        frame = RunnerFrame(time_s=time_s, rgb=observation["rgb"], depth_mm=observation["depth_mm"],
                            motor_current=observation["motor_current"], joint_pos_rad=observation["joint_pos_rad"],
                            walk_goal=observation["walk_goal"])  # fmt: skip
        out = self.policy.infer(self.policy.preprocess(frame))
        return None if out is None else np.asarray(out)


def serve(make_handler: Callable[[], Handler], host: str = "127.0.0.1", port: int = 0, *,
          ready: Callable[[str, int], None] | None = None, stop: threading.Event | None = None) -> None:  # fmt: skip
    """Accept connections on ``host:port`` (0: any free port) until ``stop`` is set, each
    served by a fresh ``make_handler()`` on its own thread. ``ready(host, port)`` is called
    once listening."""
    stop = stop or threading.Event()
    with socket.create_server((host, port)) as listener:
        listener.settimeout(0.2)
        if ready is not None:
            ready(*listener.getsockname()[:2])
        while not stop.is_set():
            try:
                conn, peer = listener.accept()
            except TimeoutError:
                continue
            threading.Thread(target=_serve_connection, args=(conn, peer, make_handler), daemon=True).start()


def _serve_connection(conn: socket.socket, peer: Any, make_handler: Callable[[], Handler]) -> None:
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    handler = make_handler()
    with conn:
        while True:
            try:
                header, arrays = protocol.receive(conn)
            except (ConnectionError, protocol.ProtocolError) as exc:
                log.info("client %s: %s", peer, exc)
                return
            kind, reply, out = header["type"], {"seq": header.get("seq")}, {}
            try:
                if kind == "hello":
                    reply.update({"type": "hello", "protocol": protocol.PROTOCOL, **handler.hello(header)})
                elif kind == "reset":
                    handler.reset()
                    reply["type"] = "ok"
                elif kind == "observe":
                    action = handler.act(arrays, float(header["time_s"]))
                    reply["type"] = "action"
                    if action is not None:
                        out["action"] = np.asarray(action)
                else:
                    reply.update({"type": "error", "message": f"unknown request {kind!r}"})
            except Exception as exc:  # the policy failed on this request: say so, keep serving
                log.exception("request %s failed", kind)
                reply.update({"type": "error", "message": f"{type(exc).__name__}: {exc}"})
            try:
                protocol.send(conn, reply, out)
            except OSError:
                return
