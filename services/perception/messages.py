"""The perception pipeline's frames and results as bus messages: an RgbdFrame decoded into
images, a FrameResult as FrameParts, a StaticPoseModel as StaticPose."""

from __future__ import annotations

import numpy as np

from schemas import BBox, Ellipsoid, FrameParts, Person, RgbdFrame, StaticPose
from schemas.perception import HoldSpread
from services.geometry.units import depth_to_mm
from services.sensor.codecs import decode_color, decode_depth

from .results import FrameResult, StaticPoseModel


def decode_frame(frame: RgbdFrame, *, max_pixels: int = 1 << 21) -> tuple[np.ndarray, np.ndarray]:
    """Colour (H, W, 3) uint8 BGR and depth (H, W) uint16 millimetres of a frame message.

    ValueError if either image is corrupt, above ``max_pixels`` or not of the intrinsics' size.
    """
    intr = frame.intrinsics
    if intr.width * intr.height > max_pixels:
        raise ValueError(
            f"frame {frame.frame_index}: {intr.width}x{intr.height} exceeds the "
            f"cap of {max_pixels} pixels"
        )
    try:
        color = decode_color(frame.color, max_pixels=max_pixels)
    except ValueError as exc:
        raise ValueError(
            f"frame {frame.frame_index}: colour is not a valid {frame.color_codec} ({exc})"
        ) from None
    if color.shape[:2] != (intr.height, intr.width):
        raise ValueError(
            f"frame {frame.frame_index}: colour is {color.shape[1]}x"
            f"{color.shape[0]}, intrinsics say {intr.width}x{intr.height}"
        )
    depth = decode_depth(
        frame.depth, frame.depth_codec, (intr.height, intr.width), max_pixels=max_pixels
    )
    # The pipeline works in millimetres; our sensor sends them, another producer may not.
    return color, depth_to_mm(depth, intr.depth_scale)


def _bbox(box) -> BBox | None:
    if box is None:
        return None
    x0, y0, x1, y1 = (int(max(0, v)) for v in box)
    return BBox(x0=x0, y0=y0, x1=max(x0, x1), y1=max(y0, y1))


def to_frame_parts(frame: RgbdFrame, res: FrameResult, in_pose: bool) -> FrameParts:
    """The frame's persons (at most 32), part boxes, state and timings as FrameParts."""
    persons = [
        Person(
            bbox=_bbox(p.bbox),
            centroid=tuple(float(c) for c in p.centroid),
            distance_m=float(max(0.0, p.distance_m)),
            n_pixels=int(p.n_pixels),
            is_user=bool(p.is_user),
        )
        for p in res.persons[:32]
    ]
    user = next((i for i, p in enumerate(persons) if p.is_user), None)
    parts = {k: _bbox(v) for k, v in res.part_boxes.items() if v is not None}
    return FrameParts(
        frame_index=frame.frame_index,
        stream_time_s=frame.stream_time_s,
        capture_time_s=frame.capture_time_s,
        state=res.state,
        persons=persons,
        user=user,
        parts=parts,
        in_static_pose=in_pose,
        timings_ms={k: float(v) for k, v in res.timings_ms.items()},
    )


def to_static_pose(frame: RgbdFrame, model: StaticPoseModel) -> StaticPose:
    """The model as the latched StaticPose message (semi-axes at least 1 mm)."""
    ellipsoids = []
    for part, e in model.ellipsoids.items():
        rot = np.asarray(e.rotation, dtype=float).reshape(3, 3)
        ellipsoids.append(
            Ellipsoid(
                part=part,
                center=tuple(float(v) for v in e.center),
                # a part seen edge-on can fit a flat ellipsoid; keep every semi-axis >= 1 mm
                axes=tuple(max(1e-3, float(abs(v))) for v in e.axes),
                rotation=tuple(float(v) for v in rot.reshape(-1)),
                n_points=int(getattr(e, "n_points", 0)),
                estimated=bool(getattr(e, "estimated", False)),
            )
        )
    return StaticPose(
        pose_id=model.pose_id,
        start_frame=model.start_frame,
        declared_frame=model.declared_frame,
        end_frame=model.end_frame,
        start_time_s=float(model.start_time_s),
        declared_time_s=float(model.declared_time_s),
        capture_time_s=frame.capture_time_s,
        ellipsoids=ellipsoids,
        gravity=tuple(float(v) for v in model.gravity),
        spread=(None if model.spread is None else HoldSpread(**model.spread.as_dict())),
        confidence=model.confidence,
    )
