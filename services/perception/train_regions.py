"""Train the skin-region classifier (`accessibot train-regions`).

1. Builds a labelled feature set from synthetic sessions: the pipeline's own skin regions of the
   user (so training sees exactly what deployment sees), each labelled from the renderer's
   per-pixel part labels: which of head (face and neck), left arm and right arm (forearm, hand,
   bare upper arm) it covers; two arms without the head are "crossed_arms" when the hands have
   swapped sides (the left hand on image left of the right hand), else arms touching.
2. Ten-fold cross-validation (grouped by session, so frames of one session never sit on both
   sides of a fold) with a grid search over the paper's seven learner families.
3. Writes models/regions-v1.joblib (the winner), models/regions-v1.json (metadata plus a portable
   numpy model) and models/regions-v1.md (the CV table). Deterministic in --seed.

    python -m services.perception.train_regions [--sessions 40] [--seed 1000] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from schemas.vocab import SKIN_REGION_CLASSES, TRUTH_LABELS

from .region_features import context_features, region_features
from .regions import MODELS_DIR
from .segmentation import head_prior

log = logging.getLogger(__name__)

T = {name: i for i, name in enumerate(TRUTH_LABELS)}
HEAD = (T["head"], T["neck"])
LEFT = (T["left_lower_arm"], T["left_hand"], T["left_upper_arm"])
RIGHT = (T["right_lower_arm"], T["right_hand"], T["right_upper_arm"])


#: Extra class for skin-coloured regions that are not body skin (skin-toned clothes): such
#: regions are handed back to the clothing instead of being forced into one of the five.
from .regions import NOT_SKIN  # noqa: E402


class _AnyRegion:
    """Stand-in classifier while collecting features (classes are not used)."""

    feature_frame = "user_box"
    features = "table2"

    def predict(self, f):
        return ["head"] * len(f)


def label_region(truth: np.ndarray) -> str | None:
    """Class of one region from its pixels' truth labels (1-D uint8), None when not body skin."""
    n = truth.size
    cnt = np.bincount(truth, minlength=len(TRUTH_LABELS))

    def share(ids):
        c = int(sum(cnt[i] for i in ids))
        return c >= 40 and c >= 0.08 * n

    head, left, right = share(HEAD), share(LEFT), share(RIGHT)
    if head and left and right:
        return "both_arms_head"
    if head and (left or right):
        return "arm_head_or_arms_touching"
    if head:
        return "head"
    if left and right:
        return None  # decided by the caller (crossed or touching)
    if left or right:
        return "lower_arm"
    return "_none"


def collect(
    seeds: list[int], *, frames_per_session: int = 24, fps: float = 30.0, seconds: float = 40.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(features_user_box + context (N, 11), features_image (N, 9), labels (N,), groups (N,))."""
    from services.sensor.world import SyntheticWorld

    from .pipeline import PerceptionPipeline

    fu, fi, ys, gs = [], [], [], []
    for seed in seeds:
        world = SyntheticWorld(seed=seed, fps=fps, seconds=seconds)
        pipe = PerceptionPipeline(
            world.intrinsics,
            fps=fps,
            gravity=world.gravity,
            region_model=_AnyRegion(),
            bg_update_rows=0,
        )
        pipe.set_background(world.background_frames(8))
        idx = np.linspace(0, len(world) - 1, frames_per_session).astype(int)
        for i in idx:
            fr = world.render(int(i))
            res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=int(i), time_s=fr.time_s)
            if res.skin_regions is None or not res.persons:
                continue
            rl, ids, _ = res.skin_regions
            x0, y0, x1, y1 = res.persons[0].bbox
            lab = fr.labels[y0:y1, x0:x1]
            user = res.persons[0]
            headp = head_prior(user.head, user.bbox, rl.shape)
            z = pipe.points(fr.depth_mm, user.bbox)[..., 2]
            ctx = context_features(rl, ids, headp, z, user.median_depth_m)
            fbox_ctx = np.hstack([region_features(rl, ids, ref_box=(0, 0, x1 - x0, y1 - y0)), ctx])
            fimg = region_features(rl, ids, image_size=(pipe.width, pipe.height))
            fimg[:, [1, 5, 7]] += x0 / pipe.width
            fimg[:, [2, 6, 8]] += y0 / pipe.height
            for k, rid in enumerate(ids):
                cls = label_region(lab[rl == rid])
                if cls is None:
                    cls = _two_arms(fr.labels)
                if cls == "_none":
                    cls = NOT_SKIN
                fu.append(fbox_ctx[k])
                fi.append(fimg[k])
                ys.append(cls)
                gs.append(seed)
    return np.array(fu), np.array(fi), np.array(ys), np.array(gs)


def _two_arms(labels: np.ndarray) -> str:
    def cx(ids):
        m = np.isin(labels, ids)
        return float(np.nonzero(m)[1].mean()) if m.any() else np.nan

    lx, rx = cx((T["left_hand"],)), cx((T["right_hand"],))
    if np.isfinite(lx) and np.isfinite(rx) and lx < rx:
        return "crossed_arms"
    return "arm_head_or_arms_touching"


def learners(seed: int) -> dict:
    """Family -> (estimator, grid). Features are standardised first where it matters."""
    from sklearn.ensemble import AdaBoostClassifier, RandomForestClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.naive_bayes import GaussianNB
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.neural_network import MLPClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC
    from sklearn.tree import DecisionTreeClassifier

    def sc(est):
        return make_pipeline(StandardScaler(), est)

    return {
        "naive_bayes": (sc(GaussianNB()), {"gaussiannb__var_smoothing": [1e-9, 1e-6, 1e-3]}),
        "logistic_regression": (
            sc(LogisticRegression(max_iter=2000)),
            {"logisticregression__C": [0.1, 1.0, 10.0, 100.0]},
        ),
        "random_forest": (
            RandomForestClassifier(random_state=seed, n_jobs=1),
            {"n_estimators": [100], "max_depth": [None, 8]},
        ),
        "knn": (sc(KNeighborsClassifier()), {"kneighborsclassifier__n_neighbors": [1, 5, 15]}),
        "adaboost_naive_bayes": (
            sc(AdaBoostClassifier(GaussianNB(), random_state=seed)),
            {
                "adaboostclassifier__n_estimators": [10, 50],
                "adaboostclassifier__learning_rate": [0.1, 1.0],
            },
        ),
        "adaboost_stumps": (
            AdaBoostClassifier(DecisionTreeClassifier(max_depth=1), random_state=seed),
            {"n_estimators": [100], "learning_rate": [0.5, 1.0]},
        ),
        "mlp": (
            sc(
                MLPClassifier(
                    max_iter=400, early_stopping=True, n_iter_no_change=15, random_state=seed
                )
            ),
            {
                "mlpclassifier__hidden_layer_sizes": [(32,), (64, 32)],
                "mlpclassifier__alpha": [1e-3],
            },
        ),
        "svm": (sc(SVC(random_state=seed)), {"svc__C": [1.0, 10.0], "svc__gamma": ["scale"]}),
    }


def predict_latency_ms(est, x: np.ndarray, *, repeats: int = 30) -> float:
    """Median wall time (ms) of one `predict` call on `x` (a frame's few regions)."""
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        est.predict(x)
        t.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(t))


def portable_spec(est) -> dict:
    """Parameters of a fitted scaler+{logistic, mlp, gaussian_nb} pipeline, as plain lists."""
    scaler, model = est.steps[0][1], est.steps[-1][1]
    base = {"scaler_mean": scaler.mean_.tolist(), "scaler_scale": scaler.scale_.tolist()}
    name = type(model).__name__
    if name == "LogisticRegression":
        return {
            **base,
            "kind": "logistic",
            "params": {"coef": model.coef_.tolist(), "intercept": model.intercept_.tolist()},
        }
    if name == "MLPClassifier":
        return {
            **base,
            "kind": "mlp",
            "params": {
                "weights": [w.tolist() for w in model.coefs_],
                "biases": [b.tolist() for b in model.intercepts_],
                "activation": model.activation,
            },
        }
    if name == "GaussianNB":
        return {
            **base,
            "kind": "gaussian_nb",
            "params": {
                "theta": model.theta_.tolist(),
                "var": model.var_.tolist(),
                "prior": model.class_prior_.tolist(),
            },
        }
    raise ValueError(f"model: {name} has no portable form")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="accessibot train-regions", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--sessions", type=int, default=40)
    ap.add_argument("--frames", type=int, default=24, help="frames sampled per session")
    ap.add_argument("--seed", type=int, default=1000, help="first session seed (dev: 1000-1999)")
    ap.add_argument("--out", type=Path, default=MODELS_DIR)
    ap.add_argument("--folds", type=int, default=10)
    ap.add_argument(
        "--max-latency-ms",
        type=float,
        default=1.0,
        help="slowest per-frame prediction a winner may have",
    )
    ap.add_argument("--dump", type=Path, default=None, help="also save the feature set (.npz)")
    args = ap.parse_args(argv)
    if args.sessions < args.folds:
        print(f"error: --sessions must be >= --folds ({args.folds})", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.WARNING)
    import warnings

    warnings.filterwarnings("ignore", category=UserWarning)  # tiny classes in some folds
    warnings.filterwarnings("ignore", category=FutureWarning)
    from sklearn.exceptions import ConvergenceWarning

    warnings.filterwarnings("ignore", category=ConvergenceWarning)
    import sklearn
    from sklearn.base import clone
    from sklearn.model_selection import GridSearchCV, StratifiedGroupKFold, cross_val_score

    t0 = time.perf_counter()
    seeds = list(range(args.seed, args.seed + args.sessions))
    fu, fi, y, g = collect(seeds, frames_per_session=args.frames)
    t_collect = time.perf_counter() - t0
    if args.dump is not None:
        np.savez(args.dump, fu=fu, fi=fi, y=y, g=g)
    counts = {c: int(np.sum(y == c)) for c in (*SKIN_REGION_CLASSES, NOT_SKIN)}
    print(
        f"{len(y)} regions from {args.sessions} sessions (seeds {seeds[0]}-{seeds[-1]}) "
        f"in {t_collect:.0f} s: {counts}"
    )
    cv = StratifiedGroupKFold(n_splits=args.folds, shuffle=True, random_state=args.seed)
    sets = {"table2": fu[:, :9], "table2+context": fu}
    rows = []
    fitted = {}
    for fs, X in sets.items():
        for name, (est, grid) in learners(args.seed).items():
            t1 = time.perf_counter()
            gs = GridSearchCV(est, grid, cv=cv, n_jobs=2, scoring="accuracy")
            gs.fit(X, y, groups=g)
            std = float(gs.cv_results_["std_test_score"][gs.best_index_])
            lat = predict_latency_ms(gs.best_estimator_, X[:5])
            rows.append(
                (
                    fs,
                    name,
                    float(gs.best_score_),
                    std,
                    gs.best_params_,
                    time.perf_counter() - t1,
                    lat,
                )
            )
            fitted[(fs, name)] = gs.best_estimator_
            print(
                f"  {fs:15s} {name:22s} {gs.best_score_:.4f} +- {std:.4f}  {lat:6.2f} ms  "
                f"{gs.best_params_}"
            )
    rows.sort(key=lambda r: -r[2])
    # The winner: the most accurate learner fast enough for every frame at 30 Hz.
    fast = [r for r in rows if r[6] <= args.max_latency_ms]
    win = fast[0] if fast else rows[0]
    win_fs, winner = win[0], win[1]
    best_t2 = max((r for r in rows if r[0] == "table2"), key=lambda r: r[2])
    # The best Table II learner on the paper's image-normalised features, for the record.
    img_acc = float(
        np.mean(cross_val_score(clone(fitted[("table2", best_t2[1])]), fi, y, groups=g, cv=cv))
    )
    portable_name = max(
        (
            r
            for r in rows
            if r[0] == win_fs and r[1] in ("logistic_regression", "mlp", "naive_bayes")
        ),
        key=lambda r: r[2],
    )[1]
    import joblib

    args.out.mkdir(parents=True, exist_ok=True)
    model = fitted[(win_fs, winner)]
    joblib.dump(model, args.out / "regions-v1.joblib")
    classes = [str(c) for c in model.classes_]
    port = fitted[(win_fs, portable_name)]
    if [str(c) for c in port.classes_] != classes:
        raise ValueError("model: class order differs between winner and portable model")
    meta = {
        "version": 1,
        "classes": classes,
        "feature_frame": "user_box",
        "features": win_fs,
        "winner": winner,
        "cv_accuracy": win[2],
        "predict_ms": win[6],
        "sklearn_version": sklearn.__version__,
        "portable_model": portable_name,
        "seed": args.seed,
        "sessions": args.sessions,
        "n_regions": int(len(y)),
        "portable": portable_spec(port),
    }
    (args.out / "regions-v1.json").write_text(json.dumps(meta, indent=1))
    lines = [
        "# Skin-region classifier regions-v1: training report",
        "",
        f"Built by `python -m services.perception.train_regions --sessions {args.sessions} "
        f"--frames {args.frames} --seed {args.seed}` (scikit-learn {sklearn.__version__}).",
        f"{len(y)} skin regions of the pipeline's own user segmentation, labelled from the "
        f"renderer's part labels; classes: {counts}.",
        f"{args.folds}-fold cross-validation grouped by session (StratifiedGroupKFold), grid "
        "search per family. Feature sets: `table2` = the paper's Table II (9 numbers), "
        "normalised in the user's bounding box; `table2+context` adds the region's share "
        "inside the head prior and its depth offset from the user (11 numbers).",
        "",
        "| features | family | CV accuracy | std | predict ms (5 regions) | best parameters "
        "| search s |",
        "|---|---|---|---|---|---|---|",
    ]
    for fs, name, acc, std, params, dt, lat in rows:
        lines.append(
            f"| {fs} | {name} | {acc:.4f} | {std:.4f} | {lat:.2f} | `{params}` | {dt:.1f} |"
        )
    lines += [
        "",
        f"Winner (most accurate with prediction <= {args.max_latency_ms} ms per frame): "
        f"**{winner}** on `{win_fs}` ({win[2]:.4f}). Best on Table II "
        f"alone: {best_t2[1]} ({best_t2[2]:.4f}); that learner on the paper's "
        f"image-normalised Table II features: {img_acc:.4f}. Paper (WEKA, 300 real poses, "
        "five classes, no reject class): AdaBoost with naive Bayes, 99.3 %.",
        f"Portable fallback (numpy only, used when scikit-learn's version differs): "
        f"{portable_name}.",
        "",
    ]
    (args.out / "regions-v1.md").write_text("\n".join(lines))
    print("\n".join(lines[-6 - len(rows) :]))
    print(f"total {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
