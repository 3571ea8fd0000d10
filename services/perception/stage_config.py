"""The tuning of each perception stage, one frozen dataclass per stage (docs/perception.md).

`PerceptionPipeline(...)`'s keyword arguments build these; `PipelineConfig.from_keywords` is
that mapping, so a bench or a test can build the same configuration and look at it. Every
field's unit is in its comment; each config checks its own values (ValueError naming the
field).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class BackgroundConfig:
    """Depth background (background.py) and its slow online update."""

    #: Learn the model from the stream's first seconds when none is set (s; 0 = wait for one).
    learn_s: float = 0.0
    #: Rows re-learnt per frame (the whole image every height / rows frames; 0 = no update).
    update_rows: int = 16
    #: Pixels within this distance of a candidate are not re-learnt (px): a person's edge is
    #: not background.
    update_margin_px: int = 8
    #: With no model (none set, learn_s 0), the readings above the floor are the candidates
    #: (floor_foreground.py) instead of no frame being read ("no_background").
    floor_fallback: bool = False

    def __post_init__(self) -> None:
        if self.learn_s < 0:
            raise ValueError(f"learn_background_s: must be >= 0, got {self.learn_s}")
        if self.update_margin_px < 0:
            raise ValueError(f"update_margin_px: must be >= 0, got {self.update_margin_px}")


@dataclass(frozen=True)
class PersonsConfig:
    """Persons and the user (persons.py, user_track.py)."""

    #: The grouping and head-and-shoulders fit run on a grid subsampled this many times.
    scale: int = 2
    #: The user is followed through failed head-and-shoulders fits this long (s).
    track_max_s: float = 30.0
    #: The user stays the user while someone else is nearer, for this long (s).
    user_switch_s: float = 3.0

    def __post_init__(self) -> None:
        if self.scale < 1:
            raise ValueError(f"persons_scale: must be >= 1, got {self.scale}")
        if self.track_max_s <= 0:
            raise ValueError(f"track_max_s: must be > 0, got {self.track_max_s}")
        if self.user_switch_s < 0:
            raise ValueError(f"user_switch_s: must be >= 0, got {self.user_switch_s}")


@dataclass(frozen=True)
class BodyModelConfig:
    """The head top and the anthropometric body model (head_shoulders.head_top, body_model.py)."""

    #: Height of the band under the head top whose median depth is the face's (m).
    head_band_m: float = 0.15
    #: Fewest rows in that band (px).
    head_band_min_rows: int = 4
    #: The head's centre plane lies this far behind the face (m).
    head_depth_m: float = 0.06


@dataclass(frozen=True)
class SegmentationConfig:
    """The part segmentation stage's grid (the segmenter itself is part_segmenter.PartSegmenter)."""

    #: Labels come on a grid subsampled this many times (1..4; boxes to +- scale px).
    scale: int = 2

    def __post_init__(self) -> None:
        if self.scale not in (1, 2, 3, 4):
            raise ValueError(f"seg_scale: must be 1..4, got {self.scale}")


@dataclass(frozen=True)
class StaticPoseConfig:
    """Stillness of the part boxes (static_pose.StillnessDetector's arguments)."""

    #: A pose is declared after this long still (s, stream clock).
    min_hold_s: float = 4.0
    #: Tolerance per box number: this fraction of the box's size along its axis ...
    rel_tolerance: float = 0.2
    #: ... but at least this much (px).
    min_tolerance: float = 5.0
    #: Numbers per part (centre x, y, width, height): a part moves when any one does.
    group_size: int = 4
    #: A frame is still while at most this many parts move (one jittering box is not movement).
    max_moving_groups: int = 1
    #: A pose ends when more than this fraction of the last 0.5 s of frames move.
    outlier_frac: float = 0.34
    #: The anchor is the running median of the run's first frames (frames).
    anchor_frames: int = 15
    #: A part is also still near any of those first frames (two segmentations flipping).
    multimodal_anchor: bool = True
    #: The features are the parts' extents between the trim and 1 - trim quantiles of their
    #: cells' columns and rows (part_labels.Segmentation.part_extents), not their full boxes:
    #: a few stray cells of a segmentation move a full box by a part's width.
    box_trim: float = 0.05

    def detector_kwargs(self) -> dict:
        """static_pose.StillnessDetector's keyword arguments (all fields but box_trim)."""
        kw = asdict(self)
        kw.pop("box_trim")
        return kw


@dataclass(frozen=True)
class HoldConfig:
    """The hold model (hold_model.py): kept frames, their fits (trunks refined on arrival), the
    declared model and refits."""

    #: Frames kept per second of stream time while still (Hz).
    keep_hz: float = 5.0
    #: Refit the model of a held pose this often (s; 0 = never).
    refit_s: float = 1.0
    #: Kept frames the declared model combines, of those before the declaring frame (medians of
    #: fits already made, on the pose -> level latency path).
    declare_frames: int = 4
    #: Kept frames a refit combines (medians too: it no longer blocks a frame for long).
    refit_frames: int = 15
    #: Weight of the upper arms' left-right line against the upper trunk's surface yaw
    #: (hold_model.combine_fits). A segmentation that flattens a twisted chest at an arm gains
    #: from it; on exact part masks it only adds the arms' own pose (docs/nisa.md, "Upper trunk
    #: on exact part masks").
    shoulder_weight: float = 0.5
    #: ... which moves the surface yaw by at most this much (deg): an arm held forward or
    #: raised puts the line far off (hold_model.shoulder_blend).
    shoulder_max_pull_deg: float = 2.0

    def __post_init__(self) -> None:
        if self.declare_frames < 1 or self.refit_frames < 1:
            raise ValueError("declare_frames and refit_frames must be >= 1")
        if not 0.0 <= self.shoulder_weight <= 1.0:
            raise ValueError(f"shoulder_weight: must be in [0, 1], got {self.shoulder_weight}")
        if not self.shoulder_max_pull_deg >= 0.0:
            raise ValueError(
                f"shoulder_max_pull_deg: must be >= 0, got {self.shoulder_max_pull_deg}"
            )
        if self.keep_hz <= 0:
            raise ValueError(f"hold_keep_hz: must be > 0, got {self.keep_hz}")


@dataclass(frozen=True)
class PipelineConfig:
    """Every stage's config, in stage order."""

    background: BackgroundConfig = field(default_factory=BackgroundConfig)
    persons: PersonsConfig = field(default_factory=PersonsConfig)
    body_model: BodyModelConfig = field(default_factory=BodyModelConfig)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    static_pose: StaticPoseConfig = field(default_factory=StaticPoseConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)

    @classmethod
    def from_keywords(
        cls,
        *,
        learn_background_s: float = 0.0,
        min_hold_s: float = 4.0,
        bg_update_rows: int = 16,
        seg_scale: int = 2,
        persons_scale: int = 2,
        hold_keep_hz: float = 5.0,
        refit_s: float = 1.0,
        declare_frames: int = 4,
        refit_frames: int = 15,
        track_max_s: float = 30.0,
        shoulder_weight: float = 0.5,
        floor_foreground: bool = False,
    ) -> PipelineConfig:
        """The configuration `PerceptionPipeline`'s tuning keywords name (same defaults)."""
        return cls(
            background=BackgroundConfig(
                learn_s=float(learn_background_s),
                update_rows=int(bg_update_rows),
                floor_fallback=bool(floor_foreground),
            ),
            persons=PersonsConfig(scale=int(persons_scale), track_max_s=float(track_max_s)),
            segmentation=SegmentationConfig(scale=int(seg_scale)),
            static_pose=StaticPoseConfig(min_hold_s=min_hold_s),
            hold=HoldConfig(
                keep_hz=float(hold_keep_hz),
                refit_s=float(refit_s),
                declare_frames=int(declare_frames),
                refit_frames=int(refit_frames),
                shoulder_weight=float(shoulder_weight),
            ),
        )
