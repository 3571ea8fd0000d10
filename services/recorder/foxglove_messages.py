"""Bus messages as Foxglove well-known messages (foxglove-sdk), pure functions, no Zenoh.

Frames: ``camera`` is the colour camera's optical frame (OpenCV: x right, y down, z forward,
metres), the frame every 3-D message of the system is already in; depth is registered to the
colour image, so both images and the calibration share it. Times are stamped with the
message's own capture time where it has one (wall clock, ns since the Unix epoch).
"""

from __future__ import annotations

import numpy as np
from foxglove.messages import (
    CameraCalibration,
    Color,
    CompressedImage,
    ImageAnnotations,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point2,
    Point3,
    PointsAnnotation,
    PointsAnnotationType,
    Pose,
    Quaternion,
    RawImage,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextAnnotation,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from schemas.interaction import OperatorAction, RobotAction, SpeechInput
from schemas.perception import FrameParts, StaticPose, UserMask
from schemas.sensor import CameraIntrinsics, RgbdFrame, SkeletonFrame
from schemas.vocab import PARTS
from services.perception.debug_images import PART_COLOURS

FRAME_ID = "camera"

#: Kinect v1 bones (joint pairs) drawn for a skeleton.
BONES: tuple[tuple[str, str], ...] = (
    ("HipCenter", "Spine"),
    ("Spine", "ShoulderCenter"),
    ("ShoulderCenter", "Head"),
    ("ShoulderCenter", "ShoulderLeft"),
    ("ShoulderLeft", "ElbowLeft"),
    ("ElbowLeft", "WristLeft"),
    ("WristLeft", "HandLeft"),
    ("ShoulderCenter", "ShoulderRight"),
    ("ShoulderRight", "ElbowRight"),
    ("ElbowRight", "WristRight"),
    ("WristRight", "HandRight"),
    ("HipCenter", "HipLeft"),
    ("HipLeft", "KneeLeft"),
    ("KneeLeft", "AnkleLeft"),
    ("AnkleLeft", "FootLeft"),
    ("HipCenter", "HipRight"),
    ("HipRight", "KneeRight"),
    ("KneeRight", "AnkleRight"),
    ("AnkleRight", "FootRight"),
)


def stamp(time_s: float) -> Timestamp:
    """A Foxglove timestamp from seconds since the Unix epoch."""
    ns = int(round(max(0.0, time_s) * 1e9))
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def part_color(part: str, alpha: float = 1.0) -> Color:
    """The part's colour (the debug images' palette, BGR 0-255 -> RGBA 0-1)."""
    b, g, r = PART_COLOURS[part]
    return Color(r=r / 255, g=g / 255, b=b / 255, a=alpha)


def camera_calibration(intr: CameraIntrinsics, time_s: float) -> CameraCalibration:
    """Pinhole calibration: K = [fx 0 cx; 0 fy cy; 0 0 1], no distortion, P = [K | 0]."""
    k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
    p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return CameraCalibration(
        timestamp=stamp(time_s),
        frame_id=FRAME_ID,
        width=intr.width,
        height=intr.height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=k,
        R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
        P=p,
    )


def color_image(frame: RgbdFrame) -> CompressedImage:
    """The frame's colour image as sent (JPEG or PNG bytes, no re-encoding)."""
    return CompressedImage(
        timestamp=stamp(frame.capture_time_s),
        frame_id=FRAME_ID,
        data=frame.color,
        format=frame.color_codec,
    )


def depth_image(depth_u16: np.ndarray, time_s: float) -> RawImage:
    """(H, W) uint16 depth (units of the intrinsics' depth_scale, 0 = none) as 16UC1."""
    d = np.ascontiguousarray(depth_u16, dtype="<u2")
    h, w = d.shape
    return RawImage(
        timestamp=stamp(time_s),
        frame_id=FRAME_ID,
        width=w,
        height=h,
        encoding="16UC1",
        step=2 * w,
        data=d.tobytes(),
    )


def mask_image(mask: UserMask, time_s: float) -> CompressedImage:
    """The user's silhouette PNG (possibly downscaled: mask.scale pixels per source pixel)."""
    return CompressedImage(
        timestamp=stamp(time_s), frame_id=FRAME_ID, data=mask.mask, format=mask.codec
    )


def part_annotations(parts: FrameParts) -> ImageAnnotations:
    """One closed outline per found part box (pixel corners x0,y0 .. x1,y1), coloured by part,
    with the part's name at its top-left corner; the user's person box in white."""
    ts = stamp(parts.capture_time_s)
    points, texts = [], []
    for part in PARTS:
        box = parts.parts.get(part)
        if box is None:
            continue
        col = part_color(part)
        points.append(
            PointsAnnotation(
                timestamp=ts,
                type=PointsAnnotationType.LineLoop,
                outline_color=col,
                thickness=2.0,
                points=[
                    Point2(x=box.x0, y=box.y0),
                    Point2(x=box.x1, y=box.y0),
                    Point2(x=box.x1, y=box.y1),
                    Point2(x=box.x0, y=box.y1),
                ],
            )
        )
        texts.append(
            TextAnnotation(
                timestamp=ts,
                position=Point2(x=box.x0, y=box.y0),
                text=part,
                font_size=12.0,
                text_color=col,
                background_color=Color(r=0, g=0, b=0, a=0.5),
            )
        )
    if parts.user is not None and 0 <= parts.user < len(parts.persons):
        b = parts.persons[parts.user].bbox
        points.append(
            PointsAnnotation(
                timestamp=ts,
                type=PointsAnnotationType.LineLoop,
                thickness=1.0,
                outline_color=Color(r=1, g=1, b=1, a=0.8),
                points=[
                    Point2(x=b.x0, y=b.y0),
                    Point2(x=b.x1, y=b.y0),
                    Point2(x=b.x1, y=b.y1),
                    Point2(x=b.x0, y=b.y1),
                ],
            )
        )
    return ImageAnnotations(timestamp=ts, points=points, texts=texts)


def rotation_to_quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a 3x3 rotation matrix (Shepperd's method, stable for every angle)."""
    r = np.asarray(r, float).reshape(3, 3)
    u, _, vt = np.linalg.svd(r)  # nearest proper rotation: fitted axes may be slightly skewed
    r = u @ vt
    if np.linalg.det(r) < 0:
        r = u @ np.diag([1.0, 1.0, -1.0]) @ vt
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    q = np.asarray(q, float)
    q /= np.linalg.norm(q)
    return float(q[0]), float(q[1]), float(q[2]), float(q[3])


def ellipsoid_scene(pose: StaticPose) -> SceneUpdate:
    """The seven-ellipsoid model in 3-D: one entity per part (``pose<id>/<part>``), a sphere
    primitive scaled to the full axis lengths (2a, 2b, 2c, metres) and rotated by the fitted
    axes, coloured by part; estimated (occluded) parts are drawn fainter."""
    ts = stamp(pose.capture_time_s)
    entities = []
    for e in pose.ellipsoids:
        qx, qy, qz, qw = rotation_to_quaternion(np.asarray(e.rotation).reshape(3, 3))
        centre = Vector3(x=e.center[0], y=e.center[1], z=e.center[2])
        sphere = SpherePrimitive(
            pose=Pose(position=centre, orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
            size=Vector3(x=2 * e.axes[0], y=2 * e.axes[1], z=2 * e.axes[2]),
            color=part_color(e.part, 0.35 if e.estimated else 0.8),
        )
        label = TextPrimitive(
            pose=Pose(position=centre, orientation=Quaternion(w=1.0)),
            billboard=True,
            font_size=12.0,
            scale_invariant=True,
            color=part_color(e.part),
            text=e.part,
        )
        entities.append(
            SceneEntity(
                timestamp=ts,
                frame_id=FRAME_ID,
                id=f"part/{e.part}",
                spheres=[sphere],
                texts=[label],
            )
        )
    return SceneUpdate(entities=entities)


def skeleton_scene(skel: SkeletonFrame) -> SceneUpdate:
    """Kinect joints (5 cm spheres) and bones (lines) of one skeleton frame, metres, camera."""
    ts = stamp(skel.capture_time_s)
    white = Color(r=0.9, g=0.9, b=0.9, a=1.0)
    spheres = [
        SpherePrimitive(
            pose=Pose(position=Vector3(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(w=1.0)),
            size=Vector3(x=0.05, y=0.05, z=0.05),
            color=white,
        )
        for p in skel.joints.values()
    ]
    pts = [
        Point3(x=skel.joints[j][0], y=skel.joints[j][1], z=skel.joints[j][2])
        for a, b in BONES
        if a in skel.joints and b in skel.joints
        for j in (a, b)
    ]
    lines = (
        [
            LinePrimitive(
                type=LinePrimitiveLineType.LineList,
                thickness=0.02,
                points=pts,
                color=white,
                pose=Pose(orientation=Quaternion(w=1.0)),
            )
        ]
        if pts
        else []
    )
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=ts, frame_id=FRAME_ID, id="skeleton", spheres=spheres, lines=lines
            )
        ]
    )


def robot_log(action: RobotAction) -> Log | None:
    """What the robot says (or its emergency stop) as a Log line; None for a silent action."""
    if action.silence:
        return Log(
            timestamp=stamp(action.time_s),
            level=LogLevel.Warning,
            name="robot",
            message="emergency stop: silent and still",
        )
    if not action.utterance:
        return None
    return Log(
        timestamp=stamp(action.time_s),
        level=LogLevel.Info,
        name="robot",
        message=f"{action.utterance} ({action.face}, {action.valence})",
    )


def speech_log(speech: SpeechInput) -> Log:
    """The participant's words as the operator typed them."""
    cat = f" [{speech.category}]" if speech.category else ""
    return Log(
        timestamp=stamp(speech.sent_time_s),
        level=LogLevel.Info,
        name=f"participant (typed by {speech.operator_id})",
        message=(speech.transcript or "(nothing said)") + cat,
    )


def operator_log(op: OperatorAction) -> Log:
    """An operator command (session start, say, pause, undo...) as a Log line."""
    detail = {
        "session_start": f"participant {op.participant_id}, {op.behaviour_type or ''} "
        f"{' then '.join(op.scenario_order or [])}".rstrip(),
        "say": op.text or "",
        "marker": op.text or "",
        "undo": f"input {op.target_id}",
    }.get(op.action, "")
    level = LogLevel.Warning if "stop" in op.action else LogLevel.Info
    return Log(
        timestamp=stamp(op.sent_time_s),
        level=level,
        name=f"operator {op.operator_id}",
        message=f"{op.action}: {detail}" if detail else op.action,
    )
