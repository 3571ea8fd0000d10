"""SyntheticWorld: an interaction script rendered frame by frame as a Kinect v1 would see it.

Camera = robot; 640 x 480, fx = fy = 525, cx = 319.5, cy = 239.5 by default. Frames are
random access and deterministic in (seed, index): `render(i)` returns colour, registered depth,
the per-pixel part labels, the Kinect skeleton and the pose truth of frame i.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .kinect import KinectModel, KinectParams
from .pose import PosedBody, PoseState, pose_body
from .primitives import Intrinsics
from .render import build_materials, composite
from .sampling import refit_holds, sample_script
from .scene import LIGHT_WORLD, render_room
from .script import InteractionScript
from .script_file import load_script
from .truth import LabelMargins, PoseTruth, measure
from .variety import frames_person, vary_script


@dataclass(frozen=True)
class FrameTruth:
    """Pose truth of one frame: measured components/level and where the script is."""

    pose: PoseTruth
    in_hold: bool
    pose_id: int  # index of the hold, -1 during a transition


@dataclass
class RenderedFrame:
    """One synthetic frame.

    color_bgr (H, W, 3) uint8; depth_mm (H, W) uint16 registered to colour (0 = no reading);
    labels (H, W) uint8 indices into schemas.vocab.TRUTH_LABELS; joints: Kinect v1 joint name
    -> (3,) camera frame metres (person's own left/right); gravity (3,) unit down, camera frame.
    """

    index: int
    time_s: float
    color_bgr: np.ndarray
    depth_mm: np.ndarray
    labels: np.ndarray
    joints: dict[str, np.ndarray]
    truth: FrameTruth
    gravity: np.ndarray


class SyntheticWorld:
    """A seeded synthetic session.

    Parameters
    ----------
    seed : int, drives the script (unless given), the room, the people and the sensor noise.
    fps : frames per second of the session clock.
    seconds : length of a sampled script (ignored when `script` is given).
    script : an InteractionScript or a path to its JSON.
    write_gravity : whether `meta` carries the true "gravity" vector.
    variety : draw the person, outfit, camera mount, distance, light, furniture near the user
        and a second person more widely than `sample_script` does (world.variety; for training
        learned segmenters). Off by default, so existing sessions render as before.
    margins : with `variety`, make the varied world an evaluation session: the mount and place
        drawn again (up to MOUNT_TRIES times) until the camera frames the person
        (`variety.frames_person`), then every hold drawn anew for the varied body and place so
        that its truth clears these margins (`sampling.refit_holds`). None (the default): the
        holds are kept as the script has them, and so is any mount (the training worlds).
    """

    def __init__(
        self,
        seed: int = 0,
        fps: float = 30.0,
        *,
        seconds: float = 60.0,
        script: InteractionScript | str | Path | None = None,
        intrinsics: Intrinsics | None = None,
        kinect: KinectParams | None = None,
        write_gravity: bool = True,
        variety: bool = False,
        margins: LabelMargins | None = None,
    ):
        if fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        if script is None:
            script = sample_script(seed, seconds)
        elif not isinstance(script, InteractionScript):
            script = load_script(script)
        light = LIGHT_WORLD
        self.intr = intrinsics or Intrinsics()
        if variety:
            script, light = _varied(script, int(seed), self.intr, margins)
        self.seed, self.fps, self.script = int(seed), float(fps), script
        self.write_gravity = write_gravity
        self.camera = script.camera
        self._r, self._t = self.camera.world_to_camera()
        self._light = self._r @ light
        self.scene = render_room(script.room, self.camera, self.intr)
        people = [(script.body, None)]
        if script.walker is not None:
            people.append((script.walker.body, "other_person"))
        self.materials, self._maps = build_materials(people)
        self.kinect = KinectModel(self.intr, np.random.default_rng([self.seed, 2]), kinect)
        self._room_holes = self.kinect.holes(self.scene.z, 0)
        self.n_frames = max(int(round(script.duration_s * self.fps)), 1)

    # --- description ----------------------------------------------------------------------
    @property
    def intrinsics(self) -> dict:
        return self.intr.as_dict()

    @property
    def gravity(self) -> np.ndarray:
        return self.camera.gravity

    @property
    def meta(self) -> dict:
        """meta.json content ("accessibot-rgbd/1"), with "gravity" when `write_gravity`."""
        i = self.intr
        m = {
            "format": "accessibot-rgbd/1",
            "fps": self.fps,
            "width": i.width,
            "height": i.height,
            "fx": i.fx,
            "fy": i.fy,
            "cx": i.cx,
            "cy": i.cy,
            "depth_scale": 0.001,
        }
        if self.write_gravity:
            m["gravity"] = [round(float(v), 9) for v in self.gravity]
        m["source"] = f"synthetic seed={self.seed}"
        return m

    def __len__(self) -> int:
        return self.n_frames

    def __iter__(self):
        for i in range(self.n_frames):
            yield self.render(i)

    # --- geometry -------------------------------------------------------------------------
    def _posed(self, t: float) -> tuple[PosedBody, PoseState, bool, int]:
        st, hold, pid = self.script.state_at(t)
        return (
            pose_body(self.script.body, st, self.camera.centre_world, self._maps[0]),
            st,
            hold,
            pid,
        )

    def _to_cam(self, pb: PosedBody):
        prims = [p.transformed(self._r, self._t) for p in pb.primitives]
        joints = {k: self._r @ v + self._t for k, v in pb.joints.items()}
        return prims, joints

    def truth(self, i: int) -> FrameTruth:
        """Pose truth of frame i without rendering it."""
        pb, _, hold, pid = self._posed(i / self.fps)
        prims, joints = self._to_cam(pb)
        return FrameTruth(measure({p.name: p for p in prims}, joints, self.gravity), hold, pid)

    def pose_rows(self, *, min_hold_s: float = 4.0) -> list[dict]:
        """poses.csv rows: one per hold that lasts >= min_hold_s inside the session.

        Components are the majority per-frame truth over the hold (sway never flips a class for
        sampled scripts; a hand-written script near a threshold may)."""
        rows = []
        for k, (s, e) in enumerate(self.script.hold_spans()):
            f0 = int(np.ceil(s * self.fps - 1e-9))
            f1 = min(int(np.ceil(e * self.fps - 1e-9)) - 1, self.n_frames - 1)
            if f1 < f0 or (f1 - f0 + 1) / self.fps < min_hold_s:
                continue
            votes: dict[tuple, int] = {}
            for i in range(f0, f1 + 1):
                p = self.truth(i).pose
                key = (p.lower_trunk, p.upper_trunk, p.lean, p.arms, p.level, p.finer)
                votes[key] = votes.get(key, 0) + 1
            key = max(votes, key=votes.get)
            rows.append(
                {
                    "start_frame": f0,
                    "end_frame": f1,
                    "lower_trunk": key[0],
                    "upper_trunk": key[1],
                    "lean": key[2],
                    "arms": key[3],
                    "level": key[4],
                    "finer": key[5],
                    "pose_id": k,
                }
            )
        return rows

    # --- rendering ------------------------------------------------------------------------
    def render(self, i: int, *, timings: dict | None = None) -> RenderedFrame:
        """Frame i (0 <= i < len(self)); `timings` (dict) collects per-part milliseconds."""
        if not 0 <= i < self.n_frames:
            raise IndexError(f"frame {i} out of range 0..{self.n_frames - 1}")
        t_s = i / self.fps
        t0 = time.perf_counter()
        pb, _, hold, pid = self._posed(t_s)
        prims, joints = self._to_cam(pb)
        all_prims = list(prims)
        ws = self.script.walker_state(t_s)
        if ws is not None:
            wb = pose_body(self.script.walker.body, ws, self.camera.centre_world, self._maps[1])
            all_prims += [p.transformed(self._r, self._t) for p in wb.primitives]
        t1 = time.perf_counter()
        comp = composite(
            all_prims, self.scene, self.materials, self.intr, self._light, timings=timings
        )
        t2 = time.perf_counter()
        holes = self._room_holes
        if comp.box is not None:
            holes = holes.copy()
            r0, r1 = max(comp.box[0] - 1, 0), min(comp.box[1] + 1, self.intr.height)
            holes[r0:r1] = self.kinect.holes(comp.z[r0:r1], i)
        depth = self.kinect.depth(comp.z, comp.ir_dropout, i, static_holes=holes)
        t3 = time.perf_counter()
        colour = self.kinect.colour(comp.colour, i, t_s)
        t4 = time.perf_counter()
        truth = FrameTruth(measure({p.name: p for p in prims}, joints, self.gravity), hold, pid)
        if timings is not None:
            for k, v in (
                ("pose", t1 - t0),
                ("composite", t2 - t1),
                ("depth_model", t3 - t2),
                ("colour_model", t4 - t3),
                ("truth", time.perf_counter() - t4),
            ):
                timings[k] = timings.get(k, 0.0) + v * 1e3
        return RenderedFrame(i, t_s, colour, depth, comp.label, joints, truth, self.gravity)

    def background_frames(self, n: int) -> list[np.ndarray]:
        """n depth frames (H, W) uint16 mm of the empty room, each with its own sensor noise."""
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        return [
            self.kinect.depth(
                self.scene.z, self.scene.ir_dropout, 1_000_000 + k, static_holes=self._room_holes
            )
            for k in range(n)
        ]


#: how many mounts a varied evaluation world draws before it gives up framing the person
MOUNT_TRIES = 50


def _varied(script, seed: int, intr: Intrinsics, margins: LabelMargins | None):
    """(script, light) of the varied world of `seed` (see SyntheticWorld's `margins`)."""
    for k in range(MOUNT_TRIES):
        # the first draw is the training world's, so a seed keeps its mount when it frames
        varied, light = vary_script(
            script, np.random.default_rng([seed, 11] if k == 0 else [seed, 11, k])
        )
        if margins is None:
            return varied, light
        if frames_person(varied, intr):
            return refit_holds(varied, margins, np.random.default_rng([seed, 12])), light
    raise ValueError(f"seed {seed}: no varied mount frames the person")
