"""The metadata of an RGB-D session folder (format "accessibot-rgbd/1"): meta.json's model, the
CSV headers and the size limits, and the error every session problem raises.

Sizes are bounded before anything is allocated: meta.json's width and height (MAX_SIDE,
MAX_PIXELS), frame indices (MAX_FRAME_INDEX), finite numbers only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from services.geometry.camera import Intrinsics

FORMAT = "accessibot-rgbd/1"
FRAMES_HEADER = ("index", "timestamp_s", "color", "depth")
POSES_HEADER = (
    "start_frame",
    "end_frame",
    "lower_trunk",
    "upper_trunk",
    "lean",
    "arms",
    "level",
    "finer",
)
JOINTS_HEADER = ("frame", "joint", "x", "y", "z")
#: largest image side and pixel count of a session (a 4096 x 4096 camera), and frame index
#: (over 90 hours at 30 fps): checked before any array is sized from them
MAX_SIDE = 16384
MAX_PIXELS = 1 << 24
MAX_FRAME_INDEX = 10_000_000
TRUTH_HEADER = (
    "index",
    "in_hold",
    "pose_id",
    "lower_trunk",
    "upper_trunk",
    "lean",
    "arms",
    "level",
    "finer",
    "lower_trunk_angle_deg",
    "upper_trunk_angle_deg",
    "lean_toward_deg",
    "lean_side_deg",
    "arms_offset_m",
    "user_distance_m",
)


class SessionFormatError(ValueError):
    """A session file is missing, corrupt or of the wrong type or size (one-line message)."""


class SessionMeta(BaseModel):
    """meta.json. Extra keys (provenance such as "source") are kept."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)

    format: Literal["accessibot-rgbd/1"]
    fps: float = Field(gt=0, le=1000)
    width: int = Field(gt=0, le=MAX_SIDE)
    height: int = Field(gt=0, le=MAX_SIDE)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    depth_scale: float = Field(gt=0, description="metres per depth unit")
    gravity: tuple[float, float, float] | None = Field(None, description="unit down, camera frame")

    @field_validator("gravity")
    @classmethod
    def _unit(cls, g):
        if g is not None and not 0.9 < math.sqrt(sum(v * v for v in g)) < 1.1:
            raise ValueError("gravity must be a unit vector")
        return g

    @field_validator("height")
    @classmethod
    def _pixels(cls, h, info):
        w = info.data.get("width")
        if w is not None and w * h > MAX_PIXELS:
            raise ValueError(f"width x height {w}x{h} exceeds {MAX_PIXELS} pixels")
        return h

    @property
    def camera(self) -> Intrinsics:
        """The camera of the session's images (depth registered to colour)."""
        return Intrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy)

    @property
    def intrinsics(self) -> dict:
        """The camera as a plain mapping (width, height, fx, fy, cx, cy). No depth_scale: the
        reader hands depth on in millimetres whatever the files store."""
        return self.camera.as_dict()


def session_error(path: Path, frame: int | None, what: str) -> SessionFormatError:
    """The one-line error for `path` (and `frame`, when it is a frame's file)."""
    where = f"{path}" + (f" (frame {frame})" if frame is not None else "")
    return SessionFormatError(f"{where}: {what}")


def read_meta(session: str | Path) -> SessionMeta:
    """meta.json of a session folder, validated; SessionFormatError names the bad field."""
    p = Path(session) / "meta.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(data, dict):
            raise session_error(p, None, f"must be a JSON object, not a {type(data).__name__}")
        return SessionMeta.model_validate(data)
    except FileNotFoundError:
        raise session_error(p, None, "missing") from None
    except json.JSONDecodeError as exc:
        raise session_error(p, None, f"not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except UnicodeDecodeError as exc:
        raise session_error(p, None, f"not UTF-8 text (byte {exc.start})") from None
    except RecursionError:
        raise session_error(p, None, "nested too deeply") from None
    except OSError as exc:
        raise session_error(p, None, f"cannot be read ({exc.strerror or exc})") from None
    except ValidationError as exc:
        e = exc.errors()[0]
        loc = ".".join(str(x) for x in e["loc"]) or "meta"
        raise session_error(p, None, f"{loc}: {e['msg']}") from None
