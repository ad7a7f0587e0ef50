"""An in-process stand-in for YARP's Python bindings, reproducing the documented behaviour
the backend must cope with (docs/safety.md, R-08 and R-07):

* ``BufferedPort.read(False)`` returns None when nothing new arrived; the backend keeps the
  old image, and only the envelope stamp says how old it is.
* ``IEncodersTimed.getEncodersTimed`` returns False on a stale read but still fills the
  buffers with the previous values and stamps.
* commands are multi-part (goal port, joints port): one part can go out while the other's
  reader has disappeared (``getOutputCount() == 0``).
* the camera pipeline can deliver BGR bytes in an ``ImageRgb``; depth is float32 metres.
* YARP's clock (``yarp.now()``) is not the loop clock: here it is offset by ``clock_offset_s``.

``FakeYarp(world)`` is installed as ``sys.modules["yarp"]`` by the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xbg.runtime.clock import FakeClock


@dataclass
class Published:
    pixels: np.ndarray
    stamp_s: float
    seq: int


@dataclass
class FakeWorld:
    """The robot side: what the camera publishes, the encoders report, who reads commands."""

    clock: FakeClock
    n_joints: int = 21
    clock_offset_s: float = 1000.0
    camera_order: str = "rgb"
    remotes: set[str] = field(default_factory=lambda: {"/depthCamera/rgbImage:o", "/depthCamera/depthImage:o",
                                                      "/walking-coordinator/humanState:i", "/walking-coordinator/goal:i"})
    published: dict[str, Published] = field(default_factory=dict)
    received: dict[str, list[list[Any]]] = field(default_factory=dict)
    connections: list[tuple[str, str, str]] = field(default_factory=list)
    q_deg: np.ndarray = field(default_factory=lambda: np.zeros(21))
    enc_stamp_s: float = 0.0
    enc_ok: bool = True
    currents: np.ndarray = field(default_factory=lambda: np.zeros(21))
    board_valid: bool = True
    _enc_cache: tuple[np.ndarray, float] | None = None
    _seq: int = 0

    def yarp_now(self) -> float:
        return self.clock.now_s() + self.clock_offset_s

    def publish_rgb(self, rgb: np.ndarray) -> None:
        """Publish an RGB image now, in the camera's channel order."""
        pixels = rgb[..., ::-1].copy() if self.camera_order == "bgr" else rgb.copy()
        self._publish("/depthCamera/rgbImage:o", pixels)

    def publish_depth_m(self, depth_m: np.ndarray) -> None:
        self._publish("/depthCamera/depthImage:o", np.asarray(depth_m, np.float32).copy())

    def _publish(self, name: str, pixels: np.ndarray) -> None:
        self._seq += 1
        self.published[name] = Published(pixels, self.yarp_now(), self._seq)

    def set_joints(self, q_deg: np.ndarray) -> None:
        """A fresh encoder sample now (when ``enc_ok``)."""
        self.q_deg = np.asarray(q_deg, np.float64).copy()
        self.enc_stamp_s = self.yarp_now()

    def encoders(self) -> tuple[bool, np.ndarray, float]:
        if self.enc_ok or self._enc_cache is None:
            self._enc_cache = (self.q_deg.copy(), self.enc_stamp_s)
        q, t = self._enc_cache
        return self.enc_ok, q, t


class _Image:
    def __init__(self, world: FakeWorld, pixels: np.ndarray | None = None) -> None:
        self._pixels = pixels
        self._external: np.ndarray | None = None

    def width(self) -> int:
        assert self._pixels is not None
        return int(self._pixels.shape[1])

    def height(self) -> int:
        assert self._pixels is not None
        return int(self._pixels.shape[0])

    def resize(self, w: int, h: int) -> None:
        pass

    def setExternal(self, buf: np.ndarray, w: int, h: int) -> None:  # noqa: N802 (YARP's name)
        assert buf.shape[:2] == (h, w)
        self._external = buf

    def copy(self, other: _Image) -> bool:
        assert self._external is not None and other._pixels is not None
        np.copyto(self._external, other._pixels.astype(self._external.dtype))
        return True


class _Stamp:
    def __init__(self) -> None:
        self._t: float | None = None

    def getTime(self) -> float:  # noqa: N802
        return -1.0 if self._t is None else self._t

    def isValid(self) -> bool:  # noqa: N802
        return self._t is not None


class _Bottle:
    def __init__(self) -> None:
        self.items: list[Any] = []

    def clear(self) -> None:
        self.items = []

    def addList(self) -> _Bottle:  # noqa: N802
        sub = _Bottle()
        self.items.append(sub)
        return sub

    def addString(self, s: str) -> None:  # noqa: N802
        self.items.append(str(s))

    def addFloat64(self, v: float) -> None:  # noqa: N802
        assert isinstance(v, float)
        self.items.append(v)

    def get(self, i: int) -> Any:
        return self.items[i]

    def size(self) -> int:
        return len(self.items)

    def to_python(self) -> list[Any]:
        return [x.to_python() if isinstance(x, _Bottle) else x for x in self.items]


class _Vector:
    def __init__(self, n: int) -> None:
        self._data = np.zeros(n)

    def data(self) -> np.ndarray:
        return self._data

    def get(self, i: int) -> float:
        return float(self._data[i])

    def size(self) -> int:
        return len(self._data)


class FakeYarp:
    """The ``yarp`` module surface the backend uses."""

    def __init__(self, world: FakeWorld) -> None:
        self.world = world
        w = world
        module = self

        class Network:
            @staticmethod
            def init() -> None:
                pass

            @staticmethod
            def fini() -> None:
                pass

            @staticmethod
            def connect(src: str, dst: str, carrier: str = "tcp") -> bool:
                if src not in w.remotes and dst not in w.remotes:
                    return False
                w.connections.append((src, dst, carrier))
                return True

        class _Port:
            def __init__(self) -> None:
                self.name = ""
                self.remote: str | None = None
                self._last_seq = 0
                self._envelope: float | None = None
                self._prepared: _Bottle | None = None

            def open(self, name: str) -> bool:
                self.name = name
                return True

            def close(self) -> None:
                pass

            def _remote(self) -> str | None:
                for src, dst, _ in w.connections:
                    if dst == self.name:
                        return src
                    if src == self.name:
                        return dst
                return None

            # reader side
            def read(self, blocking: bool = True) -> _Image | None:
                assert blocking is False, "the loop must never block on a port"
                remote = self._remote()
                item = w.published.get(remote or "")
                if item is None or item.seq == self._last_seq:
                    return None
                self._last_seq = item.seq
                self._envelope = item.stamp_s
                return _Image(w, item.pixels)

            def getEnvelope(self, stamp: _Stamp) -> bool:  # noqa: N802
                stamp._t = self._envelope
                return self._envelope is not None

            # writer side
            def prepare(self) -> _Bottle:
                if self._prepared is None:
                    self._prepared = _Bottle()
                return self._prepared

            def unprepare(self) -> None:
                self._prepared = None

            def getOutputCount(self) -> int:  # noqa: N802
                remote = self._remote()
                return int(remote is not None and remote in w.remotes)

            def write(self) -> None:
                assert self._prepared is not None, "write() without prepare()"
                remote = self._remote()
                if remote in w.remotes:
                    w.received.setdefault(remote, []).append(self._prepared.to_python())
                self._prepared = None

        class Property:
            def __init__(self) -> None:
                self.values: dict[str, Any] = {}

            def put(self, key: str, value: Any) -> None:
                self.values[key] = value

        class _Encoders:
            def getEncodersTimed(self, q: np.ndarray, t: np.ndarray) -> bool:  # noqa: N802
                ok, q_deg, stamp = w.encoders()
                q[:] = q_deg  # a stale read still fills the buffer with the previous sample
                t[:] = stamp
                return ok

        class _Currents:
            def getCurrents(self, out: np.ndarray) -> bool:  # noqa: N802
                out[:] = w.currents
                return True

        class PolyDriver:
            def __init__(self, prop: Property) -> None:
                module.driver_options = prop.values

            def isValid(self) -> bool:  # noqa: N802
                return w.board_valid

            def viewIEncodersTimed(self) -> _Encoders:  # noqa: N802
                return _Encoders()

            def viewICurrentControl(self) -> _Currents:  # noqa: N802
                return _Currents()

            def close(self) -> None:
                pass

        self.Network = Network
        self.BufferedPortImageRgb = _Port
        self.BufferedPortImageFloat = _Port
        self.BufferedPortBottle = _Port
        self.ImageRgb = lambda: _Image(w)
        self.ImageFloat = lambda: _Image(w)
        self.Stamp = _Stamp
        self.Bottle = _Bottle
        self.Vector = _Vector
        self.Property = Property
        self.PolyDriver = PolyDriver
        self.driver_options: dict[str, Any] = {}

    def now(self) -> float:
        return self.world.yarp_now()
