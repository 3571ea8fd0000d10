"""The second learned family: a small fully convolutional network (trained with torch, see
fcn_train.py; run with onnxruntime on one thread, no torch at run time).

The user's grid is resampled to a fixed metric resolution (`STEP_M` per cell, so a body has the
same size in cells near or far), the net gives class probabilities per cell, and they are
resampled back to the view's grid (bilinear) and arg-maxed on the user's pixels.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from schemas.vocab import PARTS

from .learned_features import FAR_M, GridView, grid_view
from .part_segmenter import GridLabelSegmenter, UserView

#: Metres per input cell.
STEP_M = 0.025
#: Input channels: relative depth (m, FAR_M off the user), user mask, Y / 255, (Y, Cr, Cb) -
#: face colour (/ 64, / 32, / 32), dx and dy from the head top (m), dy / stature.
N_CHANNELS = 9
#: The net's input sides must be multiples of this (three 2x poolings).
MULTIPLE = 8


def fcn_input(g: GridView) -> tuple[np.ndarray, tuple[int, int]]:
    """(N_CHANNELS, H, W) float32 input of a view (H, W multiples of MULTIPLE, zero padded
    right and below) and the (h, w) cells that cover the grid."""
    h, w = g.mask.shape
    f = 1.0 / (g.px_per_m * STEP_M)
    hm, wm = max(1, int(round(h * f))), max(1, int(round(w * f)))
    mask = cv2.resize(g.mask.view(np.uint8), (wm, hm), interpolation=cv2.INTER_NEAREST)
    rel = cv2.resize(g.rel_depth, (wm, hm), interpolation=cv2.INTER_NEAREST)
    ycc = cv2.resize(g.ycc, (wm, hm), interpolation=cv2.INTER_AREA)
    on = mask > 0
    rows = (np.arange(hm, dtype=np.float32) + 0.5) / f - 0.5
    cols = (np.arange(wm, dtype=np.float32) + 0.5) / f - 0.5
    dy = np.broadcast_to(((rows - g.head_r) / g.px_per_m)[:, None], (hm, wm))
    dx = np.broadcast_to(((cols - g.head_c) / g.px_per_m)[None, :], (hm, wm))
    d = ycc - g.face_ycc
    chans = [
        np.clip(rel, -1.0, FAR_M),
        on.astype(np.float32),
        ycc[..., 0] / 255.0,
        d[..., 0] / 64.0 * on,
        d[..., 1] / 32.0 * on,
        d[..., 2] / 32.0 * on,
        dx,
        dy,
        dy / g.stature_m,
    ]
    H, W = -(-hm // MULTIPLE) * MULTIPLE, -(-wm // MULTIPLE) * MULTIPLE
    x = np.zeros((N_CHANNELS, H, W), np.float32)
    x[0] = FAR_M
    x[:, :hm, :wm] = np.stack(chans)
    return x, (hm, wm)


def cell_targets(classes: np.ndarray, g: GridView, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) uint8 training targets of the cells: the class at each cell, 255 (ignored) off
    the user and in the padding."""
    hm, wm = shape
    t = cv2.resize(
        np.where(g.mask, classes, 255).astype(np.uint8), (wm, hm), interpolation=cv2.INTER_NEAREST
    )
    return t


class FcnSegmenter(GridLabelSegmenter):
    """model: path to the .onnx (input "x" (1, N_CHANNELS, H, W), output "logits"
    (1, C, H, W) over learned_data.CLASSES)."""

    name = "learned"

    def __init__(self, model: str | Path) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(
                str(model), opts, providers=["CPUExecutionProvider"]
            )
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ValueError(f"part model {model}: cannot load ({exc})") from None
        n_cls = self.session.get_outputs()[0].shape[1]
        cls = np.arange(n_cls if isinstance(n_cls, int) else 13)
        self._to_part = np.where(cls <= len(PARTS), cls, 0).astype(np.uint8)

    def labels(self, view: UserView) -> np.ndarray:
        g = grid_view(view)
        h, w = g.mask.shape
        out = np.zeros((h, w), np.uint8)
        ur, uc = np.nonzero(g.mask)
        if not len(ur):
            return out
        x, (hm, wm) = fcn_input(g)
        logits = self.session.run(None, {"x": x[None]})[0][0, :, :hm, :wm]
        up = cv2.resize(
            np.ascontiguousarray(logits.transpose(1, 2, 0)), (w, h), interpolation=cv2.INTER_LINEAR
        )
        if up.ndim == 2:
            up = up[..., None]
        out[ur, uc] = self._to_part[np.argmax(up[ur, uc], axis=1)]
        return out
