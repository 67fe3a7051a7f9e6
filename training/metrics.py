"""Binary metrics for the ``explored`` class and their figures (confusion matrix, ROC, PR, training curves).

Shared by training (validation and test metrics, MLflow artifacts) and ``training.evaluate``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from explorekit.nn.model import CLASS_NAMES, EXPLORED


def binary_metrics(y_true: np.ndarray, p_explored: np.ndarray, threshold: float = 0.5) -> dict[str, Any]:
    """Accuracy, precision, recall, F1 for ``explored``, the false-explored rate, AUCs and the confusion matrix.

    ``y_true`` holds class indices (1 = explored). The false-explored rate is the share of
    not-explored maps called explored: the error that stops a robot too early.
    """
    from sklearn.metrics import average_precision_score, roc_auc_score

    y_true = np.asarray(y_true, dtype=int)
    predicted = (np.asarray(p_explored) >= threshold).astype(int)
    tp = int(np.sum((predicted == EXPLORED) & (y_true == EXPLORED)))
    fp = int(np.sum((predicted == EXPLORED) & (y_true != EXPLORED)))
    fn = int(np.sum((predicted != EXPLORED) & (y_true == EXPLORED)))
    tn = int(np.sum((predicted != EXPLORED) & (y_true != EXPLORED)))
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    both = len(set(y_true.tolist())) == 2
    return {
        "n": int(len(y_true)),
        "accuracy": (tp + tn) / max(1, len(y_true)),
        "precision": precision,
        "recall": recall,
        "f1": 2 * precision * recall / (precision + recall) if precision + recall else 0.0,
        "false_explored_rate": fp / (fp + tn) if fp + tn else 0.0,
        "roc_auc": float(roc_auc_score(y_true, p_explored)) if both else float("nan"),
        "average_precision": float(average_precision_score(y_true, p_explored)) if both else float("nan"),
        "confusion": [[tn, fp], [fn, tp]],
    }


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_confusion(confusion: list[list[int]], path: Path, title: str = "") -> Path:
    """The 2×2 confusion matrix (rows true, columns predicted; not-explored first) as a PNG."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(3.6, 3.2))
    matrix = np.asarray(confusion)
    ax.imshow(matrix, cmap="Blues")
    for (r, c), value in np.ndenumerate(matrix):
        ax.text(c, r, str(value), ha="center", va="center", color="black" if value < matrix.max() / 2 else "white")
    ax.set_xticks([0, 1], CLASS_NAMES)
    ax.set_yticks([0, 1], CLASS_NAMES)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_roc_pr(y_true: np.ndarray, p_explored: np.ndarray, folder: Path, prefix: str) -> list[Path]:
    """ROC and precision-recall curves of ``explored`` as ``<prefix>_roc.png`` and ``<prefix>_pr.png``."""
    from sklearn.metrics import precision_recall_curve, roc_curve

    plt = _figure()
    paths = []
    fpr, tpr, _ = roc_curve(y_true, p_explored)
    precision, recall, _ = precision_recall_curve(y_true, p_explored)
    for name, (x, y, xlabel, ylabel) in {"roc": (fpr, tpr, "false positive rate", "true positive rate"),
                                         "pr": (recall, precision, "recall", "precision")}.items():
        fig, ax = plt.subplots(figsize=(3.6, 3.2))
        ax.plot(x, y)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{prefix} {name.upper()} (explored)", fontsize=9)
        fig.tight_layout()
        path = folder / f"{prefix}_{name}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_history(history: list[dict[str, float]], path: Path) -> Path:
    """Loss and accuracy per epoch, train and validation, as one PNG."""
    plt = _figure()
    fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.0))
    epochs = [h["epoch"] for h in history]
    for ax, key in zip(axes, ("loss", "accuracy")):
        ax.plot(epochs, [h[f"train_{key}"] for h in history], marker="o", label="train")
        ax.plot(epochs, [h[f"val_{key}"] for h in history], marker="o", label="val")
        ax.set_xlabel("epoch")
        ax.set_ylabel(key)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
