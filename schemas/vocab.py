"""Shared vocabulary of the wire contract: part names, pose classes, levels, stages.

Every service, bench and `eval` takes these names from here, so a class or a stage is spelled
once in the whole system.
"""

from __future__ import annotations

from typing import Annotated, Literal, get_args

from pydantic import StringConstraints

#: Trunk or arm orientation relative to the robot (Table I): Away, Neutral, Toward.
Orientation = Literal["A", "N", "T"]
ORIENTATIONS: tuple[str, ...] = get_args(Orientation)

#: Trunk lean (Table I). Left and right are the person's own.
Lean = Literal["upright", "forward", "back", "left", "right"]
LEANS: tuple[str, ...] = get_args(Lean)

#: NISA position accessibility level (Table III), I least to IV most accessible.
Level = Literal["I", "II", "III", "IV"]
LEVELS: tuple[str, ...] = get_args(Level)

#: Method that produced an accessibility level.
Method = Literal["multimodal", "skeleton", "truth"]
METHODS: tuple[str, ...] = get_args(Method)

#: The seven body parts of the reverse-tree ellipsoid model (paper III.C.4).
#: Left and right are the person's own.
Part = Literal[
    "head",
    "upper_trunk",
    "lower_trunk",
    "left_upper_arm",
    "left_lower_arm",
    "right_upper_arm",
    "right_lower_arm",
]
PARTS: tuple[str, ...] = get_args(Part)

#: Labels of the synthetic renderer's per-pixel ground truth image (uint8 values = index).
#: 0 is background; the seven model parts come first so that label k (1..7) is PARTS[k-1].
TRUTH_LABELS: tuple[str, ...] = (
    "background",
    *PARTS,
    "hair",
    "neck",
    "left_hand",
    "right_hand",
    "legs",
    "other_person",
    "furniture",
)

#: The paper's five skin-region configurations (III.C.2).
SkinRegionClass = Literal[
    "head",
    "lower_arm",
    "crossed_arms",
    "arm_head_or_arms_touching",
    "both_arms_head",
]
SKIN_REGION_CLASSES: tuple[str, ...] = get_args(SkinRegionClass)

#: Pipeline stages, in order. Health messages, benches and `eval` use exactly these names.
Stage = Literal[
    "decode",
    "background",
    "persons",
    "skin",
    "regions",
    "segmentation",
    "static_pose",
    "ellipsoids",
    "nisa",
]
STAGES: tuple[str, ...] = get_args(Stage)

#: Kinect v1 skeleton joints (20), person's own left and right.
KINECT_JOINTS: tuple[str, ...] = (
    "HipCenter",
    "Spine",
    "ShoulderCenter",
    "Head",
    "ShoulderLeft",
    "ElbowLeft",
    "WristLeft",
    "HandLeft",
    "ShoulderRight",
    "ElbowRight",
    "WristRight",
    "HandRight",
    "HipLeft",
    "KneeLeft",
    "AnkleLeft",
    "FootLeft",
    "HipRight",
    "KneeRight",
    "AnkleRight",
    "FootRight",
)

#: Operator's category for a participant's speech (paper V.C).
SpeechCategory = Literal["positive", "negative", "no_response", "repeat"]
SPEECH_CATEGORIES: tuple[str, ...] = get_args(SpeechCategory)

#: Robot behaviour type (paper V): Table VI vs Table VII.
BehaviourType = Literal["non_aware", "aware"]
BEHAVIOUR_TYPES: tuple[str, ...] = get_args(BehaviourType)

#: A scenario's name (paper V.B: robot_tutor, restaurant_finder). The scenarios themselves are
#: registered in services.behaviour.scenarios.registry, so a new one changes no message.
Scenario = Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9_]{0,39}$")]

#: Emotional valence of a robot action (paper V.C.2).
Valence = Literal["high_positive", "positive", "neutral", "negative"]
VALENCES: tuple[str, ...] = get_args(Valence)

#: Facial expressions (paper Fig. 7).
Face = Literal["open_mouth_smile", "closed_mouth_smile", "neutral", "sad"]
FACES: tuple[str, ...] = get_args(Face)

#: Gestures of the robot (paper Figs. 6 and 8).
Gesture = Literal["nod", "clap", "beckon", "wave", "giggle_hand_over_mouth", "trunk_sway"]
GESTURES: tuple[str, ...] = get_args(Gesture)

#: Operator actions (wizard -> behaviour). ``timeout_hold`` stops the no-response countdown
#: (the participant is thinking, or answering at length) until ``timeout_release``.
OperatorActionKind = Literal[
    "session_start",
    "pause",
    "resume",
    "stop",
    "emergency_stop",
    "say",
    "marker",
    "undo",
    "timeout_hold",
    "timeout_release",
]
OPERATOR_ACTIONS: tuple[str, ...] = get_args(OperatorActionKind)
