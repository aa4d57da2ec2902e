"""The servo camera on hardware: a Dynamixel XM430 yaw servo and an Intel RealSense RGB-D camera.

:class:`HardwarePayload` puts the two behind the payload ports of the Robot protocol
(``command_servo``, ``read_servo``, ``grab_frame``), the same ones the MuJoCo ``SimGo2`` implements,
so :class:`~talk2escape.robot.payload_dds.PayloadServer` serves either. There are no semantic labels
on hardware: frames carry an all-background label image and no label names.

A missing package or device fails at construction with :class:`PayloadHardwareError` naming it (the
serial bus and the camera both have bounded timeouts: nothing here waits forever).
"""

from __future__ import annotations

import math
import threading
from typing import Callable, Optional

import numpy as np

from talk2escape.robot.interface import CameraFrame, CameraIntrinsics, ServoState

INSTALL_HINT = "pip install '.[hardware]'"

# The sweep turns the camera 0 -> 90 -> 180 -> 270 deg without wrapping (extended-position mode),
# with a margin either side: the same range as the simulated servo (talk2escape.sim.payload.SERVO_RANGE).
SERVO_RANGE = (-0.35, 1.5 * math.pi + 0.35)


class PayloadHardwareError(RuntimeError):
    """A payload package or device is missing or does not answer; the message names it."""


# ---- Dynamixel ---------------------------------------------------------------------------------
class XM430:
    """Control-table addresses (Protocol 2.0, X series) and units."""

    DRIVE_MODE = 10  # 1 byte, EEPROM; bit 2 set = time-based profile (profile velocity read as ms)
    DRIVE_MODE_TIME_BASED = 0x04
    OPERATING_MODE = 11  # 1 byte, EEPROM (torque must be off to write it)
    MODE_POSITION = 3  # one turn, 0..4095
    MODE_EXTENDED_POSITION = 4  # multi-turn: the 270 deg view needs it
    TORQUE_ENABLE = 64  # 1 byte
    PROFILE_VELOCITY = 112  # 4 bytes, 0.229 rev/min per unit
    GOAL_POSITION = 116  # 4 bytes, ticks
    PRESENT_CURRENT = 126  # 2 bytes signed, 2.69 mA per unit
    PRESENT_VELOCITY = 128  # 4 bytes signed, 0.229 rev/min per unit
    PRESENT_POSITION = 132  # 4 bytes signed, ticks
    TICKS_PER_REV = 4096
    CENTRE_TICKS = 2048  # 0 rad (camera looking along the body heading)
    VELOCITY_UNIT = 0.229 * 2 * math.pi / 60  # rad/s per unit
    CURRENT_UNIT = 2.69e-3  # A per unit
    TORQUE_PER_AMP = 1.78  # N m / A: XM430-W350 stall 4.1 N m at 2.3 A (12 V), taken as linear


def _signed(value: int, bits: int) -> int:
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


class DynamixelServo:
    """One Dynamixel X-series servo over Protocol 2.0 (``dynamixel_sdk``).

    Angles are radians, 0 at ``centre_ticks``, counter-clockwise positive seen from above (the
    servo's own positive direction when mounted horn up; ``direction=-1`` for a servo mounted horn
    down). Every bus transaction holds a lock, so the server's threads may share the servo; the
    SDK bounds each read by its packet timeout (tens of milliseconds), so a silent bus fails, not hangs.
    """

    def __init__(self, port: str = "/dev/ttyUSB0", baud: int = 57600, servo_id: int = 1,
                 max_speed_rad_s: float = 5.5, centre_ticks: int = XM430.CENTRE_TICKS, direction: int = 1,
                 angle_range: tuple[float, float] = SERVO_RANGE, extended_position: bool = True,
                 retries: int = 2):
        try:
            import dynamixel_sdk as dxl
        except ImportError as e:
            raise PayloadHardwareError(f"dynamixel-sdk is not installed ({e}): {INSTALL_HINT}") from None
        if direction not in (1, -1):
            raise ValueError(f"DynamixelServo: direction must be 1 or -1, got {direction}")
        self.dxl = dxl
        self.port_name, self.baud, self.servo_id = port, int(baud), int(servo_id)
        self.centre_ticks, self.direction, self.angle_range = int(centre_ticks), direction, angle_range
        self._lock = threading.Lock()
        self.retries = int(retries)  # a transaction that got no (valid) status packet is sent again
        self._target = 0.0
        self.port = dxl.PortHandler(port)
        self.packet = dxl.PacketHandler(2.0)
        where = f"{port} at {self.baud} baud"
        try:
            opened = self.port.openPort()
        except Exception as e:  # pyserial: no such device, permission denied, busy
            raise PayloadHardwareError(f"cannot open the Dynamixel port {port}: {e}") from None
        if not opened:
            raise PayloadHardwareError(f"cannot open the Dynamixel port {port}")
        try:
            if not self.port.setBaudRate(self.baud):
                raise PayloadHardwareError(f"the Dynamixel port {port} does not support {self.baud} baud")
            model, result, error = self._txrx(self.packet.ping, self.port, self.servo_id)
            if result != dxl.COMM_SUCCESS:
                raise PayloadHardwareError(f"no Dynamixel servo id {self.servo_id} on {where} "
                                           f"({self.packet.getTxRxResult(result)})")
            self.model_number = int(model)
            mode = XM430.MODE_EXTENDED_POSITION if extended_position else XM430.MODE_POSITION
            drive = self._read(XM430.DRIVE_MODE, 1)
            if self._read(XM430.OPERATING_MODE, 1) != mode or drive & XM430.DRIVE_MODE_TIME_BASED:
                self._write(XM430.TORQUE_ENABLE, 1, 0)  # the EEPROM area is writable only without torque
                self._write(XM430.OPERATING_MODE, 1, mode)
                # velocity-based profile: PROFILE_VELOCITY is a speed limit, not a move duration
                self._write(XM430.DRIVE_MODE, 1, drive & ~XM430.DRIVE_MODE_TIME_BASED)
            self._write(XM430.PROFILE_VELOCITY, 4, max(1, round(max_speed_rad_s / XM430.VELOCITY_UNIT)))
            self._write(XM430.TORQUE_ENABLE, 1, 1)
            self._target = self.read().angle  # hold where it stands until commanded
        except Exception:
            self.port.closePort()
            raise

    # ---- bus ------------------------------------------------------------------------------------
    def _check(self, what: str, result: int, error: int) -> None:
        if result != self.dxl.COMM_SUCCESS:
            raise PayloadHardwareError(f"Dynamixel id {self.servo_id} on {self.port_name}: {what}: "
                                       f"{self.packet.getTxRxResult(result)}")
        if error:
            raise PayloadHardwareError(f"Dynamixel id {self.servo_id} on {self.port_name}: {what}: "
                                       f"{self.packet.getRxPacketError(error)}")

    def _txrx(self, fn, *args):
        """One transaction under the bus lock, repeated up to ``retries`` times on a communication failure
        (no reply within the SDK's packet timeout, a corrupt reply): reads and writes here are idempotent."""
        for _ in range(self.retries + 1):
            with self._lock:
                out = fn(*args)
            if out[-2] == self.dxl.COMM_SUCCESS:
                break
        return out

    def _read(self, address: int, size: int) -> int:
        fn = {1: self.packet.read1ByteTxRx, 2: self.packet.read2ByteTxRx, 4: self.packet.read4ByteTxRx}[size]
        value, result, error = self._txrx(fn, self.port, self.servo_id, address)
        self._check(f"read address {address}", result, error)
        return int(value)

    def _write(self, address: int, size: int, value: int) -> None:
        fn = {1: self.packet.write1ByteTxRx, 2: self.packet.write2ByteTxRx, 4: self.packet.write4ByteTxRx}[size]
        result, error = self._txrx(fn, self.port, self.servo_id, address, int(value) & ((1 << (8 * size)) - 1))
        self._check(f"write address {address}", result, error)

    # ---- angles ---------------------------------------------------------------------------------
    def ticks_to_angle(self, ticks: int) -> float:
        return self.direction * (ticks - self.centre_ticks) * 2 * math.pi / XM430.TICKS_PER_REV

    def angle_to_ticks(self, angle: float) -> int:
        return self.centre_ticks + round(self.direction * angle * XM430.TICKS_PER_REV / (2 * math.pi))

    def command(self, angle: float) -> None:
        lo, hi = self.angle_range
        if not (math.isfinite(angle) and lo <= angle <= hi):
            raise ValueError(f"servo angle {angle:.3f} rad outside the servo range [{lo:.3f}, {hi:.3f}]")
        self._write(XM430.GOAL_POSITION, 4, self.angle_to_ticks(angle))
        self._target = float(angle)

    def read(self) -> ServoState:
        """Current, velocity and position in one transaction (addresses 126..135)."""
        data, result, error = self._txrx(self.packet.readTxRx, self.port, self.servo_id, XM430.PRESENT_CURRENT, 10)
        self._check("read present current/velocity/position", result, error)
        b = bytes(data)
        current = _signed(int.from_bytes(b[0:2], "little"), 16) * XM430.CURRENT_UNIT
        velocity = _signed(int.from_bytes(b[2:6], "little"), 32) * XM430.VELOCITY_UNIT
        position = _signed(int.from_bytes(b[6:10], "little"), 32)
        return ServoState(angle=self.ticks_to_angle(position), velocity=self.direction * velocity,
                          target=self._target, torque=self.direction * current * XM430.TORQUE_PER_AMP)

    def close(self, torque_off: bool = False) -> None:
        try:
            if torque_off:
                self._write(XM430.TORQUE_ENABLE, 1, 0)
        finally:
            self.port.closePort()


# ---- RealSense ---------------------------------------------------------------------------------
def import_pyrealsense2():
    try:
        import pyrealsense2 as rs
    except ImportError as e:
        if "libusb" in str(e):  # the wheel needs the system's libusb
            raise PayloadHardwareError(f"pyrealsense2 cannot load its USB library ({e}): "
                                       "apt-get install libusb-1.0-0") from None
        raise PayloadHardwareError(f"pyrealsense2 is not installed ({e}): {INSTALL_HINT}") from None
    return rs


class RealSenseCamera:
    """An Intel RealSense (D400 series) colour + depth stream, depth aligned to colour.

    ``grab()`` returns (rgb uint8 HxWx3, depth float32 HxW metres, 0 = no return) with the intrinsics
    of the device's colour stream (after alignment depth shares them). ``timeout_s`` bounds every wait.
    """

    def __init__(self, width: int = 640, height: int = 480, fps: int = 30, serial: Optional[str] = None,
                 timeout_s: float = 2.0):
        rs = import_pyrealsense2()
        self.rs = rs
        self.timeout_ms = int(timeout_s * 1000)
        try:
            devices = list(rs.context().query_devices())
        except Exception as e:
            raise PayloadHardwareError(f"pyrealsense2 cannot list cameras: {e}") from None
        if not devices:
            raise PayloadHardwareError("no RealSense camera found (pyrealsense2 sees no device: "
                                       "check the USB 3 cable and `rs-enumerate-devices`)")
        serials = [d.get_info(rs.camera_info.serial_number) for d in devices]
        if serial is not None and serial not in serials:
            raise PayloadHardwareError(f"no RealSense camera with serial {serial} (found {', '.join(serials)})")
        self.pipeline = rs.pipeline()
        config = rs.config()
        if serial is not None:
            config.enable_device(serial)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as e:
            raise PayloadHardwareError(f"the RealSense camera cannot stream {width}x{height} at {fps} fps "
                                       f"(colour rgb8 + depth z16): {e}") from None
        self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())  # m per count
        self.align = rs.align(rs.stream.color)
        k = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        # D400 colour streams report (near-)zero distortion: the pinhole model is what the sim uses too
        self.intrinsics = CameraIntrinsics(int(k.width), int(k.height), float(k.fx), float(k.fy),
                                           float(k.ppx), float(k.ppy))

    def grab(self) -> tuple[np.ndarray, np.ndarray]:
        try:
            frames = self.pipeline.wait_for_frames(self.timeout_ms)
        except RuntimeError as e:
            raise PayloadHardwareError(f"RealSense: no frame within {self.timeout_ms} ms: {e}") from None
        aligned = self.align.process(frames)
        color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
        if not color or not depth:
            raise PayloadHardwareError("RealSense: a frame set without colour or depth")
        rgb = np.asanyarray(color.get_data()).copy()
        depth_m = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self.depth_scale)
        return rgb, depth_m

    def close(self) -> None:
        try:
            self.pipeline.stop()
        except Exception:  # already stopped
            pass


# ---- the payload ---------------------------------------------------------------------------------
class HardwarePayload:
    """Servo + camera behind the payload ports; ``clock`` stamps frames (the robot's clock)."""

    def __init__(self, servo: DynamixelServo, camera: RealSenseCamera, clock: Callable[[], float]):
        self.servo, self.camera, self.clock = servo, camera, clock

    def command_servo(self, angle: float) -> None:
        self.servo.command(angle)

    def read_servo(self) -> ServoState:
        return self.servo.read()

    def grab_frame(self) -> CameraFrame:
        rgb, depth = self.camera.grab()
        stamp = self.clock()
        angle = self.servo.read().angle  # measured when the frame arrived
        k = self.camera.intrinsics
        return CameraFrame(rgb=rgb, depth=depth, segmentation=np.zeros(depth.shape, np.int32), labels=(),
                           intrinsics=k, servo_angle=angle, time=stamp, pose_world=None, dropped=False)

    def close(self) -> None:
        try:
            self.camera.close()
        finally:
            self.servo.close()
