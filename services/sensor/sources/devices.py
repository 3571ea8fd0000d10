"""Live RGB-D devices, imported lazily: Intel RealSense (pyrealsense2), Azure Kinect (pyk4a),
OpenNI2 cameras such as Kinect v1 / Asus Xtion (the `openni` package, primesense bindings).

Every backend delivers depth registered (aligned) to the colour image, uint16 millimetres, and
the colour camera's intrinsics. Depth is required: an RGB-only webcam is NOT enough for this
system (background model, person extraction and the 3-D ellipsoid model all need depth).
Without the package or without a device each class raises `DeviceUnavailable` with a one-line
message. Gravity is not read from device IMUs (None): the vertical is estimated from the
scene (services.geometry.vertical.estimate_gravity).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from services.geometry.units import depth_to_mm

from .base import DeviceUnavailable, SourceFrame


def _need(module: str, package: str, what: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise DeviceUnavailable(
            f"{what}: Python package {package!r} is not installed "
            f"(pip install {package}); an RGB-only webcam is not enough, "
            f"depth is required"
        ) from None


class _LiveCamera:
    """What the live cameras share: the empty room's depth is the stream's next frames."""

    def background_frames(self, n: int) -> list[np.ndarray]:
        it = iter(self)
        return [next(it).depth_mm for _ in range(n)]


class RealSenseSource(_LiveCamera):
    """Intel RealSense D4xx: colour + depth aligned to colour (pyrealsense2)."""

    def __init__(
        self, *, width: int = 640, height: int = 480, fps: float = 30.0, serial: str | None = None
    ):
        rs = _need("pyrealsense2", "pyrealsense2", "realsense")
        self._rs, self.fps = rs, float(fps)
        self._pipe = rs.pipeline()
        cfg = rs.config()
        if serial:
            cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.color, width, height, rs.format.bgr8, int(fps))
        cfg.enable_stream(rs.stream.depth, width, height, rs.format.z16, int(fps))
        try:
            profile = self._pipe.start(cfg)
        except RuntimeError as exc:
            raise DeviceUnavailable(f"realsense: no device could be started ({exc})") from None
        self._depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        self._align = rs.align(rs.stream.color)
        ci = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = {
            "width": ci.width,
            "height": ci.height,
            "fx": ci.fx,
            "fy": ci.fy,
            "cx": ci.ppx,
            "cy": ci.ppy,
        }
        self._i = 0

    def __iter__(self) -> Iterator[SourceFrame]:
        while True:
            fs = self._align.process(self._pipe.wait_for_frames())
            c, d = fs.get_color_frame(), fs.get_depth_frame()
            if not c or not d:
                continue
            depth = depth_to_mm(np.asanyarray(d.get_data()), self._depth_scale)
            yield SourceFrame(
                self._i,
                c.get_timestamp() / 1000.0,
                np.asanyarray(c.get_data()).copy(),
                depth.copy(),
                self.intrinsics,
            )
            self._i += 1

    def close(self) -> None:
        self._pipe.stop()


class K4ASource(_LiveCamera):
    """Azure Kinect: colour 720p + depth transformed to the colour camera (pyk4a)."""

    def __init__(self, *, fps: float = 30.0, device_id: int = 0):
        pyk4a = _need("pyk4a", "pyk4a", "k4a")
        cfg = pyk4a.Config(
            color_resolution=pyk4a.ColorResolution.RES_720P,
            depth_mode=pyk4a.DepthMode.NFOV_UNBINNED,
            camera_fps=pyk4a.FPS.FPS_30 if fps > 15 else pyk4a.FPS.FPS_15,
            synchronized_images_only=True,
        )
        self._k = pyk4a.PyK4A(cfg, device_id=device_id)
        try:
            self._k.start()
        except Exception as exc:  # pyk4a raises its own K4AException types
            raise DeviceUnavailable(f"k4a: no device could be started ({exc})") from None
        k = self._k.calibration.get_camera_matrix(pyk4a.CalibrationType.COLOR)
        self.fps = 30.0 if fps > 15 else 15.0
        self.intrinsics = {
            "width": 1280,
            "height": 720,
            "fx": float(k[0, 0]),
            "fy": float(k[1, 1]),
            "cx": float(k[0, 2]),
            "cy": float(k[1, 2]),
        }
        self._i = 0

    def __iter__(self) -> Iterator[SourceFrame]:
        while True:
            cap = self._k.get_capture()
            if cap.color is None or cap.transformed_depth is None:
                continue
            yield SourceFrame(
                self._i,
                cap.color_timestamp_usec / 1e6,
                np.ascontiguousarray(cap.color[:, :, :3]),
                cap.transformed_depth.astype(np.uint16),
                self.intrinsics,
            )
            self._i += 1

    def close(self) -> None:
        self._k.stop()


class OpenNI2Source(_LiveCamera):
    """OpenNI2 device (Kinect v1 via the freenect driver, Asus Xtion, PrimeSense): depth
    registered to colour by the device (IMAGE_REGISTRATION_DEPTH_TO_COLOR)."""

    def __init__(self, *, fps: float = 30.0, redist: str | None = None):
        openni = _need("openni", "openni", "openni2")
        o2 = openni.openni2
        try:
            o2.initialize(redist) if redist else o2.initialize()
            self._dev = o2.Device.open_any()
        except Exception as exc:  # the binding raises OpenNIError / RuntimeError
            raise DeviceUnavailable(f"openni2: no device or OpenNI2 runtime ({exc})") from None
        self._o2 = o2
        self._dev.set_image_registration_mode(o2.IMAGE_REGISTRATION_DEPTH_TO_COLOR)
        self._depth = self._dev.create_depth_stream()
        self._color = self._dev.create_color_stream()
        self._depth.start()
        self._color.start()
        w = self._color.get_video_mode().resolutionX
        h = self._color.get_video_mode().resolutionY
        hfov = self._color.get_horizontal_fov()
        vfov = self._color.get_vertical_fov()
        self.fps = float(fps)
        self.intrinsics = {
            "width": w,
            "height": h,
            "fx": w / (2 * math.tan(hfov / 2)),
            "fy": h / (2 * math.tan(vfov / 2)),
            "cx": (w - 1) / 2,
            "cy": (h - 1) / 2,
        }
        self._i = 0

    def __iter__(self) -> Iterator[SourceFrame]:
        h, w = self.intrinsics["height"], self.intrinsics["width"]
        while True:
            df = self._depth.read_frame()
            cf = self._color.read_frame()
            depth = np.frombuffer(df.get_buffer_as_uint16(), np.uint16).reshape(df.height, df.width)
            rgb = np.frombuffer(cf.get_buffer_as_uint8(), np.uint8).reshape(h, w, 3)
            yield SourceFrame(
                self._i, df.timestamp / 1e6, rgb[:, :, ::-1].copy(), depth.copy(), self.intrinsics
            )
            self._i += 1

    def close(self) -> None:
        self._depth.stop()
        self._color.stop()
        self._o2.unload()
