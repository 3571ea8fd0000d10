"""Synthetic world: an articulated person in a room, rendered as a Kinect v1 sees them.

    from services.sensor.world import SyntheticWorld
    world = SyntheticWorld(seed=3, fps=30.0, seconds=20.0)
    frame = world.render(0)          # RenderedFrame: colour, depth, labels, joints, truth

Modules: body (shape, skin, clothes), wardrobe (skirts, jackets, loose clothes, long hair),
arms (arm configurations, IK), pose (posing, joints), primitives (ray-cast capsules/ellipsoids),
scene (camera mount, room), render (z-buffer), kinect (sensor model), truth (Table I/III ground
truth), script (interaction scripts), sampling (drawing them at random), script_file (reading
them from JSON), variety (the varied training worlds), world.
"""

from .primitives import Intrinsics
from .sampling import sample_script
from .script import Hold, InteractionScript, PoseSpec
from .script_file import load_script, script_from_dict
from .world import FrameTruth, RenderedFrame, SyntheticWorld

__all__ = [
    "FrameTruth",
    "Hold",
    "InteractionScript",
    "Intrinsics",
    "PoseSpec",
    "RenderedFrame",
    "SyntheticWorld",
    "load_script",
    "sample_script",
    "script_from_dict",
]
