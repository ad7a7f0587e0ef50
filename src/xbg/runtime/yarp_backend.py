"""ergoCub over YARP: RGB-D camera ports, a remote control board, and the walking coordinator.

YARP's Python bindings are not on PyPI: ``import yarp`` happens in ``YarpBackend.__init__``
and a missing module raises ``BackendUnavailableError`` naming how to get them. Everything
is converted to the training conventions here, at the boundary:

* RGB: ``channel_order`` says what the camera publishes ("rgb" for YARP's ``ImageRgb``;
  "bgr" for a pipeline that forwards OpenCV images); BGR is swapped to RGB.
* depth: YARP's ``ImageFloat`` in metres -> ``depth_m_to_mm`` (uint16 mm, as training).
* joints: ``IEncodersTimed`` reports degrees -> radians; its return code is the only sign
  of a stale read (the buffer still holds the previous values), so it is passed on as
  ``joint_ok`` and the watchdog ages the sample from the last good stamp.
* currents: ``CurrentSampler`` reads ``ICurrentControl`` at 100 Hz and runs the training
  filter (``CausalLowpass``, 2nd-order 3 Hz at 100 Hz) on those samples; ``start()`` runs it
  in a thread, tests call ``poll_once()``.
* stamps: YARP envelopes are on YARP's clock; each is converted to the loop clock keeping
  its age (``loop_now - (yarp.now() - stamp)``).

Commands: the 3-float goal goes first to ``goal_port`` (a ``Bottle`` of three float64, as
the reference writes it), then the joint references to ``joints_port`` as a
``HumanState``-shaped Bottle (walking-controllers ``HumanState.thrift``: jointNames,
positions, velocities, baseName, base origin, base orientation, base velocity, CoM position,
CoM velocity; only names + positions are used by the retargeting). The nested-struct
encoding as Bottle sub-lists is an assumption to verify on the robot. A part whose port has
no reader, or whose write raises, raises ``BackendWriteError`` (the gate then HOLDs all parts).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Literal

import numpy as np

from xbg.dataset.image import depth_m_to_mm
from xbg.runtime.backend import BackendUnavailableError, BackendWriteError
from xbg.spec.control import Observation
from xbg.runtime.clock import Clock
from xbg.spec.current_filter import CausalLowpass
from xbg.spec.errors import DataError
from xbg.spec.robot import ERGOCUB, RobotSpec

YARP_HINT = (
    "the yarp backend needs YARP's Python bindings, which are not on PyPI or Debian: install them "
    "from the robotology conda channel (`mamba install -c conda-forge -c robotology yarp`, or the "
    "robotology-superbuild with ROBOTOLOGY_USES_PYTHON=ON), then `pip install xbg[yarp]` in that env"
)


@dataclass(frozen=True, kw_only=True)
class YarpConfig:
    """Port names and conventions (defaults: the reference deployment on ergoCub)."""

    local_prefix: str = "/xbg"
    rgb_port: str = "/depthCamera/rgbImage:o"
    depth_port: str = "/depthCamera/depthImage:o"
    rgb_carrier: str = "mjpeg"
    depth_carrier: str = "udp"
    joints_port: str = "/walking-coordinator/humanState:i"
    goal_port: str = "/walking-coordinator/goal:i"
    command_carrier: str = "fast_tcp"
    robot_name: str = "ergocub"
    remote_boards: tuple[str, ...] = ("head", "torso", "left_arm", "right_arm")
    channel_order: Literal["rgb", "bgr"] = "rgb"
    current_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        if self.channel_order not in ("rgb", "bgr"):
            raise ValueError(f"channel_order must be 'rgb' or 'bgr', got {self.channel_order!r}")


def import_yarp() -> ModuleType:
    try:
        import yarp
    except ImportError as exc:
        raise BackendUnavailableError(f"cannot import yarp ({exc}): {YARP_HINT}") from None
    return yarp


class CurrentSampler:
    """Reads the arm currents at 100 Hz and low-passes them exactly as training did."""

    def __init__(self, read_currents: Any, n: int, indices: list[int], rate_hz: float) -> None:
        self._read = read_currents
        self._indices = indices
        self._buffer_n = n
        self.filter = CausalLowpass(len(indices))
        self.latest = np.zeros(len(indices))
        self.samples = 0
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def poll_once(self) -> bool:
        """Read and filter one sample; False (state unchanged) when the read failed."""
        ok, values = self._read()
        if not ok:
            return False
        x = np.asarray(values, np.float64)[self._indices][None]
        with self._lock:
            self.latest = self.filter.filter(x)[0]
            self.samples += 1
        return True

    def value(self) -> np.ndarray:
        with self._lock:
            return self.latest.copy()

    def start(self) -> None:
        def run() -> None:
            next_s = time.monotonic()
            while not self._stop.is_set():
                self.poll_once()
                next_s += self.period_s
                self._stop.wait(max(0.0, next_s - time.monotonic()))

        self._thread = threading.Thread(target=run, name="xbg-currents", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


class YarpBackend:
    """``Backend`` for ergoCub; see the module docstring for every conversion."""

    def __init__(
        self, clock: Clock, *, spec: RobotSpec = ERGOCUB, config: YarpConfig | None = None, start_threads: bool = True
    ) -> None:
        self.yarp = yarp = import_yarp()
        self.clock = clock
        self.spec = spec
        self.config = cfg = config or YarpConfig()
        yarp.Network.init()
        p = cfg.local_prefix
        self._rgb_in = self._open(yarp.BufferedPortImageRgb(), f"{p}/rgbImage:i", cfg.rgb_port, cfg.rgb_carrier, True)
        self._depth_in = self._open(yarp.BufferedPortImageFloat(), f"{p}/depthImage:i", cfg.depth_port, cfg.depth_carrier, True)
        self._goal_out = self._open(yarp.BufferedPortBottle(), f"{p}/goal:o", cfg.goal_port, cfg.command_carrier, False)
        self._joints_out = self._open(yarp.BufferedPortBottle(), f"{p}/joints:o", cfg.joints_port, cfg.command_carrier, False)
        self._driver = self._control_board()
        self._encoders = self._driver.viewIEncodersTimed()
        self._current_iface = self._driver.viewICurrentControl()
        n = spec.n_joints
        self._q_deg, self._t_s = yarp.Vector(n), yarp.Vector(n)
        self._currents = yarp.Vector(n)
        current_idx = [spec.joint_names.index(j) for j in spec.current_joints]
        self.sampler = CurrentSampler(self._read_currents, n, current_idx, cfg.current_rate_hz)
        self._rgb: np.ndarray | None = None
        self._depth_mm: np.ndarray | None = None
        self._rgb_stamp_s = self._depth_stamp_s = -np.inf
        self._last_q_rad = np.full(n, np.nan)
        self._joint_stamp_s = -np.inf
        if start_threads:
            self.sampler.start()

    # -- setup ---------------------------------------------------------------------------------
    def _open(self, port: Any, local: str, remote: str, carrier: str, reader: bool) -> Any:
        """Open ``local`` and connect it from (reader) or to (writer) ``remote``."""
        if not port.open(local):
            raise BackendUnavailableError(f"cannot open YARP port {local}")
        src, dst = (remote, local) if reader else (local, remote)
        if not self.yarp.Network.connect(src, dst, carrier):
            port.close()
            raise BackendUnavailableError(f"cannot connect {src} -> {dst} ({carrier}); is the remote running?")
        return port

    def _control_board(self) -> Any:
        yarp, cfg = self.yarp, self.config
        prop = yarp.Property()
        prop.put("device", "remotecontrolboardremapper")
        prop.put("localPortPrefix", f"{cfg.local_prefix}/controlboard")
        axes, boards = yarp.Bottle(), yarp.Bottle()
        names = axes.addList()
        for name in self.spec.model_joint_names:
            names.addString(name)
        remotes = boards.addList()
        for board in cfg.remote_boards:
            remotes.addString(f"/{cfg.robot_name}/{board}")
        prop.put("axesNames", axes.get(0))
        prop.put("remoteControlBoards", boards.get(0))
        driver = yarp.PolyDriver(prop)
        if not driver.isValid():
            raise BackendUnavailableError(
                f"cannot open the remote control board remapper for {cfg.remote_boards} of /{cfg.robot_name}"
            )
        return driver

    def _read_currents(self) -> tuple[bool, np.ndarray]:
        ok = bool(self._current_iface.getCurrents(self._currents.data()))
        return ok, np.array([self._currents.get(i) for i in range(self._currents.size())])

    # -- Backend -------------------------------------------------------------------------------
    def _to_loop_s(self, yarp_stamp_s: float) -> float:
        return self.clock.now_s() - (self.yarp.now() - yarp_stamp_s)

    def _envelope_s(self, port: Any) -> float:
        stamp = self.yarp.Stamp()
        port.getEnvelope(stamp)
        return self._to_loop_s(stamp.getTime()) if stamp.isValid() else self.clock.now_s()

    def read(self) -> Observation:
        yarp = self.yarp
        camera_ok = True
        img = self._rgb_in.read(False)  # None: no new frame since the last read
        if img is not None:
            h, w = img.height(), img.width()
            buf = np.zeros((h, w, 3), np.uint8)
            view = yarp.ImageRgb()
            view.resize(w, h)
            view.setExternal(buf, w, h)
            view.copy(img)
            self._rgb = buf[..., ::-1].copy() if self.config.channel_order == "bgr" else buf
            self._rgb_stamp_s = self._envelope_s(self._rgb_in)
        else:
            camera_ok = False
        dimg = self._depth_in.read(False)
        if dimg is not None:
            h, w = dimg.height(), dimg.width()
            buf_m = np.zeros((h, w), np.float32)
            view_f = yarp.ImageFloat()
            view_f.resize(w, h)
            view_f.setExternal(buf_m, w, h)
            view_f.copy(dimg)
            self._depth_mm = depth_m_to_mm(buf_m)  # YARP depth is float32 metres
            self._depth_stamp_s = self._envelope_s(self._depth_in)
        else:
            camera_ok = False
        if self._rgb is None or self._depth_mm is None:
            raise DataError("no frame received yet", source=f"{self.config.rgb_port} / {self.config.depth_port}")
        joint_ok = bool(self._encoders.getEncodersTimed(self._q_deg.data(), self._t_s.data()))
        q_rad = np.deg2rad([self._q_deg.get(i) for i in range(self.spec.n_joints)])
        if joint_ok:
            self._last_q_rad = q_rad
            self._joint_stamp_s = self._to_loop_s(max(self._t_s.get(i) for i in range(self.spec.n_joints)))
        return Observation(
            rgb=self._rgb, depth_mm=self._depth_mm, camera_stamp_s=self._rgb_stamp_s, depth_stamp_s=self._depth_stamp_s,
            joint_pos_rad=q_rad, motor_current=self.sampler.value(), joint_stamp_s=self._joint_stamp_s,
            camera_ok=camera_ok, joint_ok=joint_ok,
        )  # fmt: skip

    def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        q = np.asarray(joint_ref_rad, np.float64)
        w = np.asarray(walk_goal, np.float64)
        finite = np.isfinite(q).all() and np.isfinite(w).all()
        if q.shape != (self.spec.n_joints,) or w.shape != (3,) or not finite:
            raise BackendWriteError(f"refusing a command of shapes {q.shape}, {w.shape} or non-finite")
        goal = self._goal_out.prepare()
        goal.clear()
        for v in w:
            goal.addFloat64(float(v))
        self._write(self._goal_out, self.config.goal_port)
        msg = self._joints_out.prepare()
        msg.clear()
        _human_state(msg, self.spec.model_joint_names, q)
        self._write(self._joints_out, self.config.joints_port)

    def _write(self, port: Any, remote: str) -> None:
        if port.getOutputCount() == 0:
            port.unprepare()
            raise BackendWriteError(f"no reader connected on {remote}")
        try:
            port.write()
        except Exception as exc:
            raise BackendWriteError(f"write to {remote} failed: {exc}") from exc

    def close(self) -> None:
        self.sampler.stop()
        for port in (self._rgb_in, self._depth_in, self._goal_out, self._joints_out):
            port.close()
        self._driver.close()
        self.yarp.Network.fini()


def _human_state(msg: Any, names: tuple[str, ...], q_rad: np.ndarray) -> None:
    """Fill ``msg`` with walking-controllers' ``HumanState`` layout (see module docstring)."""
    joint_names = msg.addList()
    for name in names:
        joint_names.addString(name)
    for values in (q_rad, np.zeros(len(names))):  # positions, velocities
        lst = msg.addList()
        for v in values:
            lst.addFloat64(float(v))
    msg.addString("root_link")  # baseName (unused by the retargeting)
    _floats(msg.addList(), (0.0, 0.0, 0.0))  # baseOriginWRTGlobal
    orientation = msg.addList()  # Quaternion: w, imaginary (x, y, z)
    orientation.addFloat64(1.0)
    _floats(orientation.addList(), (0.0, 0.0, 0.0))
    _floats(msg.addList(), (0.0,) * 6)  # baseVelocityWRTGlobal
    _floats(msg.addList(), (0.0, 0.0, 0.0))  # CoMPositionWRTGlobal
    _floats(msg.addList(), (0.0, 0.0, 0.0))  # CoMVelocityWRTGlobal


def _floats(lst: Any, values: tuple[float, ...]) -> None:
    for v in values:
        lst.addFloat64(float(v))
