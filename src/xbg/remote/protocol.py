"""The policy-server protocol ``xbg-policy-1``: one observation out, one action back, per tick.

Over one TCP connection, request and reply alternate. Every message is a frame::

    u32 big-endian  header length H
    u32 big-endian  payload length P
    H bytes         header: UTF-8 JSON object with "type", and "arrays": [{"name", "dtype", "shape"}, ...]
    P bytes         the arrays' raw bytes, C order, little-endian, one after another in "arrays" order

Messages (client = ``xbg eval --policy-server``, server = the policy):

- ``hello`` -> ``hello``: the client names the protocol and the robot's layout (``joint_names``,
  ``current_joints``, ``walk_names``, ``state_names``, ``action_names``, ``camera_hz``); the
  server answers with the protocol, its ``name`` and optionally the ``image_size`` it wants
  the camera rendered at (square, px).
- ``reset`` -> ``ok``: a new trial; forget everything seen.
- ``observe`` (``seq``, ``time_s``; arrays ``rgb`` uint8 (H, W, 3) RGB, ``depth_mm`` uint16
  (H, W), ``joint_pos_rad`` float64 (21,) rad, ``motor_current`` float64 (8,) low-passed,
  ``walk_goal`` float64 (3,): the goal sent on the previous tick) -> ``action`` (the same
  ``seq``; array ``action`` float32 or float64 (24,) = ``[joint_pos_rad 21, walk_goal 3]``, or
  no array: nothing to propose yet).
- any request -> ``error`` (``message``): the server could not answer it.

A reply that is late is never used: the client waits one deadline, then goes on without it
(the gate HOLDs), and drops a reply whose ``seq`` is not the one it waits for.
Only the standard library and numpy, so a server can copy this file.
"""

from __future__ import annotations

import json
import socket
import struct
from typing import Any

import numpy as np

PROTOCOL = "xbg-policy-1"
MAX_HEADER_BYTES = 1 << 20
MAX_PAYLOAD_BYTES = 1 << 28
_LENGTHS = struct.Struct(">II")


class ProtocolError(Exception):
    """A frame that is not ``xbg-policy-1``: names what was wrong."""


def encode(header: dict[str, Any], arrays: dict[str, np.ndarray] | None = None) -> bytes:
    """One frame of ``header`` (a JSON object) with ``arrays`` as its payload."""
    arrays = arrays or {}
    parts, described = [], []
    for name, value in arrays.items():
        a = np.ascontiguousarray(value)
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        described.append({"name": name, "dtype": a.dtype.str, "shape": list(a.shape)})
        parts.append(a.tobytes())
    head = json.dumps({**header, "arrays": described}).encode()
    payload = b"".join(parts)
    return _LENGTHS.pack(len(head), len(payload)) + head + payload


def decode(head: bytes | bytearray, payload: bytes | bytearray) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The header and arrays of one frame's two parts."""
    try:
        header = json.loads(head)
    except ValueError as exc:
        raise ProtocolError(f"header is not JSON ({exc})") from None
    if not isinstance(header, dict) or not isinstance(header.get("type"), str):
        raise ProtocolError("header must be a JSON object with a string 'type'")
    arrays, offset = {}, 0
    for entry in header.pop("arrays", []):
        try:
            dtype, shape = np.dtype(entry["dtype"]), tuple(int(n) for n in entry["shape"])
            size = dtype.itemsize * int(np.prod(shape, dtype=np.int64))
        except (KeyError, TypeError, ValueError) as exc:
            raise ProtocolError(f"bad array description {entry!r} ({exc})") from None
        if offset + size > len(payload):
            raise ProtocolError(f"array {entry.get('name')!r} runs past the payload ({offset + size} > {len(payload)} bytes)")
        arrays[str(entry["name"])] = np.frombuffer(payload, dtype, count=int(np.prod(shape)), offset=offset).reshape(shape)
        offset += size
    if offset != len(payload):
        raise ProtocolError(f"payload has {len(payload) - offset} bytes no array describes")
    return header, arrays


def send(sock: socket.socket, header: dict[str, Any], arrays: dict[str, np.ndarray] | None = None) -> None:
    sock.sendall(encode(header, arrays))


def receive(sock: socket.socket) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The next frame on ``sock``; ConnectionError when the peer closed it, ProtocolError when
    the frame is malformed, ``socket.timeout`` (TimeoutError) as the socket's timeout says."""
    head_len, payload_len = _LENGTHS.unpack(_read_exactly(sock, _LENGTHS.size))
    if head_len > MAX_HEADER_BYTES or payload_len > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f"frame of {head_len} + {payload_len} bytes is larger than the protocol allows")
    return decode(_read_exactly(sock, head_len), _read_exactly(sock, payload_len))


def _read_exactly(sock: socket.socket, n: int) -> bytearray:
    """``n`` bytes; a bytearray, so the arrays decoded from it are writable (torch warns on others)."""
    buffer = bytearray(n)
    view, got = memoryview(buffer), 0
    while got < n:
        k = sock.recv_into(view[got:], n - got)
        if k == 0:
            raise ConnectionError("the peer closed the connection")
        got += k
    return buffer


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port); ValueError naming what is wrong."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)
