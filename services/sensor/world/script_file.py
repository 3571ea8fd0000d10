"""Interaction scripts read from JSON (`accessibot generate --script`, `SyntheticWorld(script=
PATH)`): what a file leaves out (camera, room, body, placement) is drawn from its seed by the
sampler, so this module sits above both script.py and sampling.py."""

from __future__ import annotations

import json
from pathlib import Path

from .arms import ARM_CONFIGS
from .body import BodyShape
from .sampling import sample_script
from .scene import Box, Camera, Room
from .script import Hold, InteractionScript, PoseSpec, Walker


def script_from_dict(d: dict) -> InteractionScript:
    """Script from a dict; missing camera/room/body/placement are drawn from `seed`."""
    if not isinstance(d, dict):
        # a bad file rather than a bad call: ValueError, as every other script problem
        raise ValueError(f"script: must be a JSON object, got {type(d).__name__}")  # noqa: TRY004
    if not isinstance(d.get("holds"), list) or not d["holds"]:
        raise ValueError("script: holds must be a non-empty list")
    try:
        seed = int(d.get("seed", 0))
        base = sample_script(seed, float(d.get("duration_s", 30.0)), n_holds=1)
        cam = Camera(**d["camera"]) if "camera" in d else base.camera
        room = base.room
        if "room" in d:
            r = dict(d["room"])
            r["boxes"] = tuple(
                Box(**{k: tuple(v) if isinstance(v, list) else v for k, v in b.items()})
                for b in r.get("boxes", ())
            )
            room = Room(**{k: tuple(v) if isinstance(v, list) else v for k, v in r.items()})
        body = BodyShape.from_dict(d["body"]) if "body" in d else base.body
        holds = [
            Hold(
                PoseSpec(**h["pose"]),
                float(h.get("hold_s", 7.0)),
                float(h.get("transition_s", 1.2)),
            )
            for h in d["holds"]
        ]
        for h in holds:
            if h.pose.arms not in ARM_CONFIGS:
                raise ValueError(f"holds: arms must be one of {', '.join(ARM_CONFIGS)}")
        walker = None
        if d.get("walker"):
            wd = dict(d["walker"])
            wd["body"] = BodyShape.from_dict(wd["body"])
            walker = Walker(**wd)
        dur = float(d.get("duration_s", sum(h.hold_s + h.transition_s for h in holds)))
        return InteractionScript(
            seed,
            dur,
            cam,
            room,
            body,
            float(d.get("x", base.x)),
            float(d.get("z", base.z)),
            holds,
            walker,
        )
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"script: bad or missing field ({exc})") from None


def load_script(path: str | Path) -> InteractionScript:
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"script {path}: cannot read JSON ({exc})") from None
    try:
        return script_from_dict(d)
    except (ValueError, OverflowError) as exc:
        raise ValueError(f"{path}: {exc}") from None
