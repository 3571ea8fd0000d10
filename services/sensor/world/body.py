"""Body shape and appearance of one synthetic person: segment sizes, skin, hair and clothes.

Sizes in metres. Colours are BGR albedo in 0..1 (as OpenCV stores images). Skin tones run from
very light to very dark along a measured-looking curve; shirt colours include some close to skin
tones on purpose (a skin detector must not rely on clothes differing from skin). Sleeves end
between the shoulder and just above the elbow so the forearms are bare, as the paper requires.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import numpy as np

#: Skin tones (BGR, 0..1) from very light to very dark; sampled by interpolation.
SKIN_TONES = np.array(
    [
        [0.80, 0.86, 0.98],
        [0.66, 0.76, 0.92],
        [0.50, 0.62, 0.82],
        [0.36, 0.49, 0.70],
        [0.24, 0.35, 0.52],
        [0.15, 0.22, 0.34],
        [0.10, 0.14, 0.22],
    ]
)

HAIR_COLOURS = np.array(
    [
        [0.05, 0.05, 0.06],
        [0.08, 0.12, 0.20],
        [0.15, 0.25, 0.40],
        [0.35, 0.55, 0.75],
        [0.55, 0.56, 0.58],
        [0.10, 0.15, 0.35],
    ]
)

#: Clothing colours; the last rows are deliberately skin-like (beige, tan, brown, pink).
CLOTH_COLOURS = np.array(
    [
        [0.55, 0.25, 0.10],
        [0.15, 0.15, 0.60],
        [0.20, 0.50, 0.20],
        [0.85, 0.85, 0.85],
        [0.10, 0.10, 0.10],
        [0.45, 0.45, 0.45],
        [0.60, 0.30, 0.50],
        [0.20, 0.60, 0.80],
        [0.35, 0.20, 0.15],
        [0.10, 0.30, 0.10],
        [0.62, 0.75, 0.88],
        [0.40, 0.55, 0.72],
        [0.22, 0.33, 0.50],
        [0.65, 0.65, 0.90],
    ]
)
TROUSER_COLOURS = np.array(
    [
        [0.35, 0.20, 0.10],
        [0.15, 0.15, 0.15],
        [0.50, 0.50, 0.50],
        [0.30, 0.40, 0.50],
        [0.05, 0.05, 0.05],
        [0.45, 0.55, 0.60],
    ]
)


@dataclass(frozen=True)
class BodyShape:
    """Segment sizes (metres) and colours (BGR 0..1) of one person."""

    hip_height: float = 0.92  # floor to hip joint
    lower_trunk_length: float = 0.24  # hip joint to waist
    upper_trunk_length: float = 0.34  # waist to shoulder line
    lower_half_width: float = 0.17
    lower_half_depth: float = 0.11
    upper_half_width: float = 0.18
    upper_half_depth: float = 0.11
    shoulder_half_width: float = 0.19  # shoulder joint offset from the midline
    neck_length: float = 0.09
    neck_radius: float = 0.055
    head_semi_axes: tuple[float, float, float] = (0.078, 0.11, 0.095)  # width, height, depth
    upper_arm_length: float = 0.29
    upper_arm_radius: float = 0.048
    forearm_length: float = 0.26
    forearm_radius: float = 0.038
    hand_length: float = 0.17
    hand_half_width: float = 0.045
    hand_half_thickness: float = 0.022
    thigh_radius: float = 0.075
    shin_radius: float = 0.052
    skin: tuple[float, float, float] = (0.50, 0.62, 0.82)
    hair: tuple[float, float, float] = (0.08, 0.12, 0.20)
    hair_cover: float = 0.0  # clip offset: larger = less hair on the forehead
    shirt: tuple[float, float, float] = (0.55, 0.25, 0.10)
    trousers: tuple[float, float, float] = (0.15, 0.15, 0.15)
    shoes: tuple[float, float, float] = (0.08, 0.08, 0.08)
    sleeve_fraction: float = 0.5  # of the upper arm covered by the sleeve, from the shoulder
    shirt_tucked: bool = False  # waistband at the waist (True) or shirt over the hips
    # Wardrobe of the varied training worlds (world.variety); at these defaults a body is
    # posed and rendered exactly as before, and `as_dict` leaves them out.
    skirt_length: float = 0.0  # hip joint to hem (m); 0 = trousers
    skirt: tuple[float, float, float] = (0.30, 0.20, 0.45)
    jacket_length: float = 0.0  # open jacket's hem below the waist (m); 0 = no jacket
    jacket: tuple[float, float, float] = (0.20, 0.20, 0.25)
    hair_length: float = 0.0  # long hair: how far below the shoulder line it falls (m)
    loose: float = 0.0  # clothes wider than the body: extra girth of trunk and sleeves (fraction)

    @property
    def head_top_height(self) -> float:
        """Floor to the top of the head standing upright (m)."""
        return (
            self.hip_height
            + self.lower_trunk_length
            + self.upper_trunk_length
            + self.neck_length
            + 2 * self.head_semi_axes[1]
        )

    def as_dict(self) -> dict:
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        for k in WARDROBE_FIELDS:
            if getattr(self, k) == getattr(_DEFAULT, k):
                del d[k]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> BodyShape:
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"body has unknown fields: {', '.join(sorted(unknown))}")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


_DEFAULT = BodyShape()
WARDROBE_FIELDS = ("skirt_length", "skirt", "jacket_length", "jacket", "hair_length", "loose")


def _pick(rng: np.random.Generator, table: np.ndarray, jitter: float = 0.03) -> tuple:
    c = table[rng.integers(len(table))] + rng.normal(0.0, jitter, 3)
    return tuple(float(x) for x in np.clip(c, 0.02, 0.98))


def skin_tone(u: float) -> tuple[float, float, float]:
    """Skin albedo (BGR) at position u in [0, 1] from very light (0) to very dark (1)."""
    x = float(np.clip(u, 0.0, 1.0)) * (len(SKIN_TONES) - 1)
    i = min(int(x), len(SKIN_TONES) - 2)
    c = SKIN_TONES[i] * (1 - (x - i)) + SKIN_TONES[i + 1] * (x - i)
    return tuple(float(v) for v in c)


def sample_body(rng: np.random.Generator) -> BodyShape:
    """A random adult: height 1.55-1.95 m, girth 0.85-1.25, any skin tone, random clothes."""
    s = float(rng.uniform(1.55, 1.95)) / 1.75
    g = float(rng.uniform(0.85, 1.25))
    hair = _pick(rng, HAIR_COLOURS, 0.02)
    return BodyShape(
        hip_height=0.92 * s,
        lower_trunk_length=0.24 * s,
        upper_trunk_length=0.34 * s,
        lower_half_width=0.165 * s * g,
        lower_half_depth=0.105 * s * g,
        upper_half_width=0.175 * s * (0.5 + 0.5 * g),
        upper_half_depth=0.105 * s * g,
        shoulder_half_width=0.19 * s * (0.6 + 0.4 * g),
        neck_length=0.09 * s,
        neck_radius=0.055 * s * (0.7 + 0.3 * g),
        head_semi_axes=(0.078 * s, 0.11 * s, 0.095 * s),
        upper_arm_length=0.29 * s,
        upper_arm_radius=0.046 * s * g,
        forearm_length=0.26 * s,
        forearm_radius=0.037 * s * (0.5 + 0.5 * g),
        hand_length=0.17 * s,
        hand_half_width=0.045 * s,
        hand_half_thickness=0.022 * s,
        thigh_radius=0.075 * s * g,
        shin_radius=0.052 * s * (0.5 + 0.5 * g),
        skin=skin_tone(float(rng.uniform(0.0, 1.0))),
        hair=hair,
        hair_cover=float(rng.uniform(-0.25, 0.25)),
        shirt=_pick(rng, CLOTH_COLOURS),
        trousers=_pick(rng, TROUSER_COLOURS),
        shoes=_pick(rng, np.array([[0.05, 0.05, 0.05], [0.15, 0.2, 0.3], [0.8, 0.8, 0.8]]), 0.02),
        sleeve_fraction=float(rng.uniform(0.25, 0.85)),
        shirt_tucked=bool(rng.random() < 0.4),
    )


def widen_body(rng: np.random.Generator, base: BodyShape | None = None) -> BodyShape:
    """A body drawn beyond `sample_body`'s range, for training learned segmenters: stature
    1.40-2.05 m, girth 0.75-1.50, each limb's length +-15 % on its own, sleeves from none to the
    wrist's edge of the elbow, and in a third of draws a shirt of the person's own skin tone (a
    segmenter must not rely on clothes differing from skin). `base` keeps its colours where
    given (hair, trousers)."""
    s = float(rng.uniform(1.40, 2.05)) / 1.75
    g = float(rng.uniform(0.75, 1.50))
    limb = rng.uniform(0.85, 1.15, 4)
    b = base or sample_body(rng)
    skin = skin_tone(float(rng.uniform(0.0, 1.0)))
    shirt = b.shirt
    if rng.random() < 0.33:
        shirt = tuple(
            float(v) for v in np.clip(np.asarray(skin) + rng.normal(0, 0.04, 3), 0.02, 0.98)
        )
    return replace(
        b,
        hip_height=0.92 * s * float(limb[3]),
        lower_trunk_length=0.24 * s,
        upper_trunk_length=0.34 * s * float(rng.uniform(0.9, 1.1)),
        lower_half_width=0.165 * s * g,
        lower_half_depth=0.105 * s * g,
        upper_half_width=0.175 * s * (0.5 + 0.5 * g),
        upper_half_depth=0.105 * s * g,
        shoulder_half_width=0.19 * s * (0.6 + 0.4 * g) * float(rng.uniform(0.92, 1.08)),
        neck_length=0.09 * s * float(rng.uniform(0.8, 1.2)),
        neck_radius=0.055 * s * (0.7 + 0.3 * g),
        head_semi_axes=tuple(
            float(v) for v in np.array([0.078, 0.11, 0.095]) * s * rng.uniform(0.9, 1.12, 3)
        ),
        upper_arm_length=0.29 * s * float(limb[0]),
        upper_arm_radius=0.046 * s * g,
        forearm_length=0.26 * s * float(limb[1]),
        forearm_radius=0.037 * s * (0.5 + 0.5 * g),
        hand_length=0.17 * s * float(limb[2]),
        hand_half_width=0.045 * s,
        hand_half_thickness=0.022 * s,
        thigh_radius=0.075 * s * g,
        shin_radius=0.052 * s * (0.5 + 0.5 * g),
        skin=skin,
        hair_cover=float(rng.uniform(-0.35, 0.3)),
        shirt=shirt,
        sleeve_fraction=float(rng.uniform(0.0, 0.95)),
        shirt_tucked=bool(rng.random() < 0.4),
    )
