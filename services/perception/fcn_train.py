"""Training of the fully convolutional part segmenter (learned_fcn) with torch (the `train`
extra), exported to ONNX. Reproducible from a seed; one checkpoint per epoch, so an
interrupted run resumes at the last finished epoch with the same result.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from .learned_data import CLASSES, labelled_views
from .learned_fcn import N_CHANNELS, cell_targets, fcn_input
from .learned_features import FAR_M, grid_view

log = logging.getLogger(__name__)

#: Training crops, cells (2.4 m x 1.6 m at STEP_M): head top in the first rows, head centred.
CROP = (96, 64)


def build_chunk(
    seeds: list[int], *, frames_per_seed: int, variety: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(X (N, N_CHANNELS, *CROP) float16, Y (N, *CROP) uint8 targets, 255 = ignored)."""
    xs, ys = [], []
    H, W = CROP
    for lv in labelled_views(seeds, frames_per_seed=frames_per_seed, variety=variety):
        g = grid_view(lv.view)
        x, (hm, wm) = fcn_input(g)
        t = cell_targets(lv.classes, g, (hm, wm))
        c0 = int(round((g.head_c + 0.5) * hm / g.mask.shape[0] - 0.5)) - W // 2
        xo = np.zeros((N_CHANNELS, H, W), np.float32)
        xo[0] = FAR_M
        yo = np.full((H, W), 255, np.uint8)
        src_c = slice(max(c0, 0), min(c0 + W, wm))
        dst_c = slice(src_c.start - c0, src_c.stop - c0)
        rows = min(H, hm)
        xo[:, :rows, dst_c] = x[:, :rows, src_c]
        yo[:rows, dst_c] = t[:rows, src_c]
        xs.append(xo.astype(np.float16))
        ys.append(yo)
    if not xs:
        return np.zeros((0, N_CHANNELS, H, W), np.float16), np.zeros((0, H, W), np.uint8)
    return np.stack(xs), np.stack(ys)


def make_net(width: int = 16):
    import torch.nn as nn

    def block(cin, cout, dil=1):
        return nn.Sequential(
            nn.Conv2d(cin, cout, 3, padding=dil, dilation=dil, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
            nn.Conv2d(cout, cout, 3, padding=dil, dilation=dil, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            w = width
            self.e1, self.e2 = block(N_CHANNELS, w), block(w, 2 * w)
            self.e3, self.e4 = block(2 * w, 2 * w), block(2 * w, 3 * w, dil=2)
            self.pool = nn.MaxPool2d(2)
            self.up = nn.Upsample(scale_factor=2, mode="nearest")
            self.d3, self.d2 = block(5 * w, 2 * w), block(4 * w, 2 * w)
            self.d1 = block(3 * w, w)
            self.head = nn.Conv2d(w, len(CLASSES), 1)

        def forward(self, x):
            import torch

            a = self.e1(x)
            b = self.e2(self.pool(a))
            c = self.e3(self.pool(b))
            d = self.e4(self.pool(c))
            c = self.d3(torch.cat([self.up(d), c], 1))
            b = self.d2(torch.cat([self.up(c), b], 1))
            a = self.d1(torch.cat([self.up(b), a], 1))
            return self.head(a)

    return Net()


def train_fcn(
    x: np.ndarray,
    y: np.ndarray,
    work: Path,
    *,
    seed: int,
    epochs: int,
    batch: int = 16,
    lr: float = 3e-3,
) -> object:
    """The net after `epochs` epochs over (x, y), resuming from work/fcn_epoch_*.pt."""
    import torch

    torch.manual_seed(seed)
    torch.set_num_threads(1)
    net = make_net()
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=lr, total_steps=epochs * (-(-len(y) // batch))
    )
    done = sorted(work.glob("fcn_epoch_*.pt"))
    start = 0
    if done:
        ck = torch.load(done[-1], weights_only=False)
        net.load_state_dict(ck["net"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        start = ck["epoch"] + 1
    # Rare classes (forearms, hands) weigh more: 1 / sqrt(frequency), mean 1.
    freq = np.bincount(y[y != 255], minlength=len(CLASSES)).astype(float) + 1.0
    wts = 1.0 / np.sqrt(freq)
    wts = torch.tensor(wts / wts.mean(), dtype=torch.float32)
    loss_fn = torch.nn.CrossEntropyLoss(weight=wts, ignore_index=255)
    t0 = time.perf_counter()
    for ep in range(start, epochs):
        net.train()
        order = np.random.default_rng([seed, 61, ep]).permutation(len(y))
        total = 0.0
        for i in range(0, len(order), batch):
            idx = order[i : i + batch]
            xb = torch.from_numpy(x[idx].astype(np.float32))
            yb = torch.from_numpy(y[idx].astype(np.int64))
            if np.random.default_rng([seed, 67, ep, i]).random() < 0.5:
                # Mirror: the person's left becomes their right, and dx changes sign.
                xb = torch.flip(xb, [3])
                xb[:, 6] = -xb[:, 6]
                yb = torch.flip(yb, [2])
                yb = _swap_sides(yb)
            opt.zero_grad()
            loss = loss_fn(net(xb), yb)
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
        torch.save(
            {
                "net": net.state_dict(),
                "opt": opt.state_dict(),
                "sched": sched.state_dict(),
                "epoch": ep,
            },
            work / f"fcn_epoch_{ep:03d}.pt",
        )
        log.info(
            "epoch %d/%d: loss %.4f (%.0f s)",
            ep + 1,
            epochs,
            total / len(y),
            time.perf_counter() - t0,
        )
    return net


def _swap_sides(y):
    out = y.clone()
    for a, b in (
        ("left_upper_arm", "right_upper_arm"),
        ("left_lower_arm", "right_lower_arm"),
        ("left_hand", "right_hand"),
    ):
        ia, ib = CLASSES.index(a), CLASSES.index(b)
        out[y == ia], out[y == ib] = ib, ia
    return out


def export_onnx(net, path: Path) -> None:
    import torch

    net.eval()
    dummy = torch.zeros(1, N_CHANNELS, CROP[0], CROP[1])
    torch.onnx.export(
        net,
        (dummy,),
        str(path),
        input_names=["x"],
        output_names=["logits"],
        dynamic_axes={"x": {2: "h", 3: "w"}, "logits": {2: "h", 3: "w"}},
        opset_version=17,
        dynamo=False,
    )
