"""Skin-region classification into the paper's five configurations (III.C.2).

The shipped model lives in `models/`: `regions-v1.json` (metadata, the class list, the feature
frame, the sklearn version it was trained with, and a *portable* model: scaler plus the
parameters of a logistic-regression / MLP / Gaussian naive-Bayes model that numpy alone evaluates)
and `regions-v1.joblib` (the cross-validation winner as a scikit-learn estimator). The joblib
model is used only when the installed scikit-learn has the same version it was saved with;
otherwise the portable model is used and a warning logged, so a version change never breaks or
silently alters the pipeline. Rebuild with `python -m services.perception.train_regions`.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from schemas.vocab import SKIN_REGION_CLASSES

log = logging.getLogger(__name__)

#: Internal reject class: skin-coloured but not body skin (e.g. a skin-toned shirt).
NOT_SKIN = "not_skin"

MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_MODEL = MODELS_DIR / "regions-v1.json"


class RegionModelError(ValueError):
    """The region model file is missing or unreadable."""


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


class PortableModel:
    """Numpy evaluation of a scaler + {logistic, mlp, gaussian_nb} parameter set."""

    def __init__(self, spec: dict) -> None:
        self.kind = spec["kind"]
        self.mean = np.asarray(spec["scaler_mean"], float)
        self.scale = np.asarray(spec["scaler_scale"], float)
        params = spec["params"]
        self.p = {
            k: (
                [np.asarray(a, float) for a in v]
                if k in ("weights", "biases")
                else np.asarray(v, float)
            )
            for k, v in params.items()
            if k != "activation"
        }
        self.activation = params.get("activation", "relu")
        if self.kind not in ("logistic", "mlp", "gaussian_nb"):
            raise RegionModelError(f"region model: unknown portable kind {self.kind!r}")

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, float) - self.mean) / self.scale
        p = self.p
        if self.kind == "logistic":
            return _softmax(z @ p["coef"].T + p["intercept"])
        if self.kind == "mlp":
            h = z
            ws, bs = p["weights"], p["biases"]
            for i, (w, b) in enumerate(zip(ws, bs, strict=False)):
                h = h @ w + b
                if i < len(ws) - 1:
                    h = np.maximum(h, 0.0) if self.activation == "relu" else np.tanh(h)
            return _softmax(h)
        # Gaussian naive Bayes
        theta, var, prior = p["theta"], p["var"], p["prior"]
        ll = -0.5 * (np.log(2 * np.pi * var)[None] + (z[:, None, :] - theta[None]) ** 2 / var[None])
        jl = ll.sum(axis=2) + np.log(prior)[None]
        return _softmax(jl)


@runtime_checkable
class RegionModel(Protocol):
    """What the paper segmenter needs of a region classifier: `feature_frame` "user_box" (Table
    II features normalised in the user's box) or "image"; `features` "table2" ((R, 9)) or
    "table2+context" ((R, 11)); `predict` gives one class name per row."""

    feature_frame: str
    features: str

    def predict(self, features: np.ndarray) -> list[str]: ...


class RegionClassifier:
    """Predicts SKIN_REGION_CLASSES names (plus the reject class NOT_SKIN) from (R, 9) Table II
    features, or (R, 11) with the two context features when the model says
    features == "table2+context"."""

    def __init__(self, path: str | Path | None = None, *, allow_joblib: bool = True) -> None:
        path = Path(path) if path is not None else DEFAULT_MODEL
        if not path.is_file():
            raise RegionModelError(f"region model: {path} not found (run accessibot train-regions)")
        try:
            meta = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise RegionModelError(f"region model: cannot read {path}: {exc}") from exc
        self.meta = meta
        self.classes = tuple(meta["classes"])
        if set(self.classes) - set(SKIN_REGION_CLASSES) - {NOT_SKIN}:
            raise RegionModelError(f"region model: unknown classes in {path}")
        self.feature_frame = meta.get("feature_frame", "image")
        self.features = meta.get("features", "table2")
        self.n_features = 11 if self.features == "table2+context" else 9
        self.portable = PortableModel(meta["portable"])
        self.estimator = None
        self.source = "portable:" + self.portable.kind
        jl = path.with_suffix(".joblib")
        if allow_joblib and jl.is_file():
            try:
                import sklearn

                if sklearn.__version__ == meta.get("sklearn_version"):
                    import joblib

                    self.estimator = joblib.load(jl)
                    self.source = "joblib:" + meta.get("winner", "?")
                else:
                    log.warning(
                        "region model %s was saved with scikit-learn %s, installed %s: "
                        "using the portable %s model",
                        jl.name,
                        meta.get("sklearn_version"),
                        sklearn.__version__,
                        self.portable.kind,
                    )
            except Exception as exc:  # a corrupt or foreign pickle must not stop perception
                log.warning("region model %s not loaded (%s): using the portable model", jl, exc)
                self.estimator = None

    def predict_proba(self, features: np.ndarray) -> np.ndarray:
        f = np.asarray(features, float).reshape(-1, self.n_features)
        if f.shape[0] == 0:
            return np.zeros((0, len(self.classes)))
        if self.estimator is not None and hasattr(self.estimator, "predict_proba"):
            return self.estimator.predict_proba(f)
        return self.portable.predict_proba(f)

    def predict(self, features: np.ndarray) -> list[str]:
        f = np.asarray(features, float).reshape(-1, self.n_features)
        if f.shape[0] == 0:
            return []
        if self.estimator is not None:
            return [str(c) for c in self.estimator.predict(f)]
        p = self.portable.predict_proba(f)
        return [self.classes[i] for i in np.argmax(p, axis=1)]
