"""The learned body-part segmenter: a per-pixel decision forest over depth-difference, position
and colour features (learned_features), trained on the synthetic world's part labels
(`accessibot train-parts`, train_parts.py).

It reads only the `UserView` (colour, depth, user mask, head-and-shoulders fit, body model) and
the shipped model file: no truth at inference.
"""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import numpy as np

from schemas.vocab import PARTS

from .learned_context import AutoContext, load_model, probability_map
from .learned_features import GridView, features, grid_view
from .learned_forest import Forest
from .part_segmenter import GridLabelSegmenter, UserView

MODEL_DIR = Path(__file__).parent / "models"
DEFAULT_MODEL = MODEL_DIR / "parts-forest-v4.npz"


@functools.lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int) -> Forest | AutoContext:
    """One load per model file (every pipeline shares the read-only arrays)."""
    return load_model(path)


def sample_grid(mask: np.ndarray, px_per_m: float, step_m: float) -> tuple[int, int, np.ndarray]:
    """The sub-grid the forest classifies: stride s (grid pixels, odd), offset o, and the
    (ceil(h / s), ceil(w / s)) bool mask of its cells on the user; cell (i, j) is grid pixel
    (o + s i, o + s j), about `step_m` metres apart on the body at `px_per_m` grid pixels per
    metre."""
    h, w = mask.shape
    # An odd stride s with samples at o + s i, o = (s - 1) / 2, is exactly the grid that
    # cv2.resize's pixel-centre convention interpolates from.
    s = max(1, 2 * int(round((step_m * px_per_m - 1) / 2)) + 1)
    o = (s - 1) // 2
    sub = np.zeros((-(-h // s), -(-w // s)), bool)
    sub[: len(range(o, h, s)), : len(range(o, w, s))] = mask[o::s, o::s]
    return s, o, sub


class LearnedSegmenter(GridLabelSegmenter):
    """Labels every user pixel (with a depth reading) of the view's grid with the most probable
    class of the forest; classes other than the seven parts (hair, neck, hands, legs) come out
    as 0. model: a Forest, a two-stage AutoContext (learned_context), a path to either's .npz,
    or None for the shipped model; step_m: spacing (metres on the body) of the pixels the
    forest classifies (see `labels`)."""

    name = "learned"

    def __init__(
        self, model: Forest | AutoContext | str | Path | None = None, *, step_m: float = 0.02
    ) -> None:
        if not step_m > 0:
            raise ValueError(f"step_m: must be > 0, got {step_m}")
        self.step_m = float(step_m)
        if not isinstance(model, (Forest, AutoContext)):
            path = Path(model) if model is not None else DEFAULT_MODEL
            try:
                model = _load(str(path.resolve()), path.stat().st_mtime_ns)
            except (OSError, ValueError, KeyError) as exc:
                raise ValueError(f"part model {path}: cannot read ({exc})") from None
        self.auto_context = model if isinstance(model, AutoContext) else None
        self.forest = model.stage1 if self.auto_context else model
        if self.auto_context is not None:
            # Both stages' bank columns, gathered once per frame, and where each stage's are
            # in that gather: fixed by the model, so worked out here rather than every frame.
            bank2 = self.auto_context.split_columns()[0]
            self._need = np.union1d(self.forest.columns, bank2)
            self._stage1_at = np.searchsorted(self._need, self.forest.columns)
            self._stage2_at = np.searchsorted(self._need, bank2)
        cls = np.asarray(model.classes)
        self._to_part = np.where(cls <= len(PARTS), cls, 0).astype(np.uint8)

    def labels(self, view: UserView) -> np.ndarray:
        """(h, w) uint8 part labels (1..7, 0 = none) on the view's grid.

        The forest runs on a sub-grid about `step_m` apart on the body (a fixed number of
        samples per square metre whatever the distance); its class probabilities are
        interpolated bilinearly to every user pixel of the grid (over user samples only), and
        pixels with no user sample around are classified directly. A two-stage model's second
        forest then reclassifies the sub-grid's samples from the first's probabilities around
        them; the lone pixels keep the first stage's."""
        g = grid_view(view)
        h, w = g.mask.shape
        out = np.zeros((h, w), np.uint8)
        s, o, sub = sample_grid(g.mask, g.px_per_m, self.step_m)
        hs, ws = sub.shape
        rows, cols = np.nonzero(sub)
        if not len(rows):
            return out
        ur, uc = np.nonzero(g.mask)
        if s > 1:
            # A user pixel is lone when the samples it is interpolated from are (nearly) all off
            # the user: the interpolated sample mask, which is the weight channel of `prob`
            # below, is < 1e-3. Knowing them before the forest runs puts them in the samples'
            # call: one walk of the trees, not two.
            weight = cv2.resize(
                sub.astype(np.float32), (ws * s, hs * s), interpolation=cv2.INTER_LINEAR
            )
            lone = np.nonzero(weight[ur, uc] < 1e-3)[0]
        else:
            lone = np.zeros(0, np.intp)
        n_cls = len(self._to_part)
        all_r = np.concatenate([o + rows * s, ur[lone]])
        all_c = np.concatenate([o + cols * s, uc[lone]])
        if self.auto_context is None:
            p = self._proba(g, all_r, all_c)
        else:
            p = self._two_stage(g, all_r, all_c, rows, cols, sub.shape, s)
        prob = np.zeros((hs, ws, n_cls + 1), np.float32)
        prob[rows, cols, :n_cls] = p[: len(rows)]
        prob[rows, cols, n_cls] = 1.0  # the weight: how much of a pixel's value is user samples
        if s > 1:
            acc = cv2.resize(prob, (ws * s, hs * s), interpolation=cv2.INTER_LINEAR)[ur, uc]
        else:
            acc = prob[ur, uc]
        lab = np.argmax(acc[:, :n_cls], axis=1)
        lab[lone] = np.argmax(p[len(rows) :], axis=1)
        out[ur, uc] = self._to_part[lab]
        return out

    def _proba(self, g, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        x = features(g, self.forest.bank, rows, cols, self.forest.columns)
        return self.forest.predict_proba(x)

    def _two_stage(
        self,
        g: GridView,
        rows: np.ndarray,
        cols: np.ndarray,
        sub_rows: np.ndarray,
        sub_cols: np.ndarray,
        sub_shape: tuple[int, int],
        s: int,
    ) -> np.ndarray:
        """Probabilities of grid pixels (rows, cols), whose first len(sub_rows) are the
        sub-grid's cells (sub_rows, sub_cols): both stages' bank features in one gather, then
        stage 1 on every pixel and stage 2 on the cells."""
        x = features(g, self.forest.bank, rows, cols, self._need)
        p = self.forest.predict_proba(x[:, self._stage1_at])
        n = len(sub_rows)
        pmap = probability_map(sub_shape, sub_rows, sub_cols, p[:n])
        x2 = x[:n, self._stage2_at]
        p[:n] = self.auto_context.second(x2, p[:n], pmap, g.px_per_m / s, sub_rows, sub_cols)
        return p
