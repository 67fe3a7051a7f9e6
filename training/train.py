"""Fine-tuning the termination classifier: EfficientNet-B1, 2 classes, on a generated data set.

``python -m training.train [overrides]`` (config ``training/conf/train.yaml``). Adam, class-weighted
cross entropy or episode-balanced batches (``training.sampling``), 90° rotation, flip and zoom-out
augmentation, early stopping on validation loss (of every val map, or of the val sources named in
``select_sources``). A resume state is saved every ``save_every_steps`` steps and
after every epoch in ``output_dir``; rerunning the same command continues from it and reaches the same step
count as an uninterrupted run. The best validation model is written as an ``explorekit.nn.model`` checkpoint
with the label-rule version, the training-data summary and the validation and test (held-out buildings) metrics. MLflow receives the
curves, the confusion matrix, ROC and PR figures, and the manifest; the checkpoint is written first,
so a tracking failure loses nothing.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from explorekit.nn.input_encoding import ENCODINGS, encode
from explorekit.nn.model import (
    CLASS_NAMES,
    FEATURE_STAGES,
    OUTPUT_STRIDES,
    CheckpointMetadata,
    Classifier,
    build_model,
    configure_torch_threads,
    save_checkpoint,
)
from explorekit.nn.specks import check_speck_fraction
from explorekit.validation import ConfigError, check_choice, check_range
from training.artefacts import RAY_STYLES
from training.conf_io import load_config, parse_args
from training.data import DatasetError, SplitData, augment, label_rule, load_framed_split, read_manifest, reference_heat
from training.distill import class_activation, distillation_loss, shape_loss
from training.domain import check_domain, discriminator, domain_loss, source_mask
from training.labels import LabelRule
from training.metrics import binary_metrics, plot_confusion, plot_history, plot_roc_pr
from training.operating_point import fold_margin, row_sources, strictest_threshold
from training.sampling import EpisodeBalancedSampler
from training.teacher import check_teacher, teacher_loss, teacher_mask

RESUME_FILE = "resume.pt"
BEST_FILE = "best_weights.pt"


def resolve_device(name: str) -> torch.device:
    """``auto`` → CUDA when present, else CPU; ``cpu``/``cuda`` as given (``cuda`` without a GPU is an error)."""
    check_choice("device", name, ("auto", "cpu", "cuda"))
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device='cuda' but torch sees no CUDA device; use device=auto or device=cpu")
    return torch.device("cuda" if name in ("auto", "cuda") and torch.cuda.is_available() else "cpu")


def validate(cfg: dict[str, Any]) -> None:
    """Range checks of the training options, before any data is read."""
    check_range("input_size", cfg["input_size"], low=32, high=1024, integer=True)
    check_range("batch_size", cfg["batch_size"], low=1, high=1024, integer=True)
    check_range("epochs", cfg["epochs"], low=1, integer=True)
    check_range("lr", cfg["lr"], low=0.0, low_open=True)
    check_range("patience", cfg["patience"], low=1, integer=True)
    check_range("save_every_steps", cfg["save_every_steps"], low=1, integer=True)
    check_range("threads", cfg["threads"], low=1, high=256, integer=True)
    check_choice("balance", cfg["balance"], ("class_weights", "episode", "none"))
    check_choice("batch_norm", cfg["batch_norm"], ("train", "frozen"))
    check_range("frozen_stages", cfg["frozen_stages"], low=0, high=FEATURE_STAGES - 1, integer=True)
    if int(cfg["frozen_stages"]) > 0 and not cfg["pretrained"]:
        raise ConfigError(f"frozen_stages={cfg['frozen_stages']} keeps stages as loaded, but pretrained is null: "
                          "freezing a fresh network keeps random filters; give pretrained= or set frozen_stages=0")
    check_range("late_weight", cfg["late_weight"], low=0.0, high=100.0)
    check_teacher(cfg)
    check_domain(cfg)
    check_source_weights(cfg.get("source_weights"), str(cfg["balance"]))
    check_range("saliency_weight", cfg["saliency_weight"], low=0.0, high=100.0)
    check_range("saliency_shape_weight", cfg["saliency_shape_weight"], low=0.0, high=100.0)
    if cfg["missing_heat_max_fraction"] is not None:
        check_range("missing_heat_max_fraction", cfg["missing_heat_max_fraction"], low=0.0, high=1.0)
        if float(cfg["saliency_weight"]) == 0 and float(cfg["saliency_shape_weight"]) == 0:
            raise ConfigError(f"missing_heat_max_fraction={cfg['missing_heat_max_fraction']} gives reference heat that only "
                              "saliency_weight or saliency_shape_weight > 0 trains towards; set one, or leave it null")
    check_range("zoom_probability", cfg["zoom_probability"], low=0.0, high=1.0)
    check_range("zoom_thin_walls", cfg["zoom_thin_walls"], low=0.0, high=1.0)
    check_range("artefact_probability", cfg["artefact_probability"], low=0.0, high=1.0)
    check_choice("artefact_rays", cfg["artefact_rays"], RAY_STYLES)
    check_choice("downscale", cfg["downscale"], ("area", "walls", "levels"))
    check_choice("output_stride", cfg["output_stride"], OUTPUT_STRIDES)
    check_range("margin_fraction", cfg["margin_fraction"], low=0.0, high=10.0)
    check_speck_fraction("speck_fraction", cfg["speck_fraction"])
    check_choice("encoding", cfg["encoding"], ENCODINGS)
    low, high = cfg["zoom_range"]
    if not 0.1 <= low <= high <= 1.0:
        raise ConfigError(f"zoom_range={list(cfg['zoom_range'])!r} must be [low, high] with 0.1 ≤ low ≤ high ≤ 1")
    if cfg["max_steps_per_epoch"] is not None:
        check_range("max_steps_per_epoch", cfg["max_steps_per_epoch"], low=1, integer=True)
    if cfg["max_minutes"] is not None:
        check_range("max_minutes", cfg["max_minutes"], low=0.0, low_open=True)
    if cfg["max_val_false_explored"] is not None:
        check_range("max_val_false_explored", cfg["max_val_false_explored"], low=0.0, high=1.0)
    check_choice("amp", cfg["amp"], ("auto", "off", "bf16"))
    check_range("load_workers", cfg["load_workers"], low=1, high=256, integer=True)


def check_source_weights(weights: Any, balance: str) -> None:
    """``source_weights`` is null or a ``{source: number}`` mapping, and only with ``balance=episode``."""
    if weights is None:
        return
    numbers = isinstance(weights, dict) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in weights.values())
    if not numbers:
        raise ConfigError(f"source_weights={weights!r} must be a mapping of source to weight, e.g. {{published: 1.0, sim9c: 1.0}}")
    if balance != "episode":
        raise ConfigError(f"source_weights={weights!r} needs balance=episode (got balance={balance!r})")


def autocast(cfg: dict[str, Any], device: torch.device) -> Any:
    """bf16 autocast for the forward pass on CUDA (``amp=auto`` or ``bf16``); a no-op context on CPU or ``amp=off``."""
    if cfg["amp"] == "bf16" and device.type != "cuda":
        raise ConfigError("amp='bf16' needs device=cuda; use amp=auto (bf16 on CUDA, off on CPU) or amp=off")
    enabled = device.type == "cuda" and cfg["amp"] != "off"
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=enabled)


def preprocess_batch(classifier: Classifier, images: np.ndarray, device: torch.device) -> torch.Tensor:
    """``classifier.preprocess`` of every image, done on ``device`` for the whole batch (the same arithmetic)."""
    size = classifier.input_size
    if images.dtype != np.uint8 or images.shape[1:] != (size, size):
        raise ValueError(f"classifier input must be grey uint8 images of shape {(size, size)}, got {images.dtype} {images.shape[1:]}")
    grey = torch.from_numpy(np.ascontiguousarray(images)).to(device)
    return classifier.normalise(encode(grey, classifier.metadata.encoding))


def _load_pretrained(model: torch.nn.Module, path: str, keep_head: bool, key: str = "pretrained") -> None:
    """B1 weights from a local file: ImageNet, or an earlier stage's state dict (``best_weights.pt``).

    The 2-class head is freshly initialised unless ``keep_head``, which needs a file with a 2-class head
    (continuing a stage at another learning rate, say). ``key`` is the option that named the file, for the errors.
    """
    file = Path(path).expanduser()
    if not file.is_file():
        raise ConfigError(f"{key}={path!r} is not a file; give a local EfficientNet-B1 state dict (explorekit never downloads)")
    state = torch.load(file, map_location="cpu", weights_only=True)
    if keep_head:
        head = {k: v for k, v in state.items() if k.startswith("classifier.")}
        expected = {k: v.shape for k, v in model.state_dict().items() if k.startswith("classifier.")}
        if {k: v.shape for k, v in head.items()} != expected:
            cause, hint = ("pretrained_head=true but ", "; set pretrained_head=false") if key == "pretrained" else ("", "")
            raise ConfigError(f"{cause}{key}={path!r} has no {len(CLASS_NAMES)}-class head "
                              f"({ {k: tuple(v.shape) for k, v in head.items()} }){hint}")
    else:
        state = {k: v for k, v in state.items() if not k.startswith("classifier.")}
    missing, unexpected = model.load_state_dict(state, strict=False)
    if unexpected or any(not k.startswith("classifier.") for k in missing):
        raise ConfigError(f"{key}={path!r} does not fit EfficientNet-B1 (missing {missing[:3]}, unexpected {unexpected[:3]})")


def logits(classifier: Classifier, images: np.ndarray, batch_size: int, device: torch.device,
           cast: Any = None) -> torch.Tensor:
    """The network's two logits for every image ``[N, 2]`` (fp32, CPU), in batches, forward only (under ``cast``)."""
    module = classifier.module.eval()
    out = []
    with torch.inference_mode(), contextlib.nullcontext() if cast is None else cast:
        for start in range(0, len(images), batch_size):
            out.append(module(preprocess_batch(classifier, images[start : start + batch_size], device)).float().cpu())
    return torch.cat(out) if out else torch.zeros((0, 2))


def predict(classifier: Classifier, images: np.ndarray, batch_size: int, device: torch.device,
            cast: Any = None) -> np.ndarray:
    """P(explored) for every image, in batches, forward only (under ``cast``, e.g. ``autocast``)."""
    return torch.softmax(logits(classifier, images, batch_size, device, cast), dim=1)[:, 1].numpy()


def _loss(p: np.ndarray, labels: np.ndarray, criterion: torch.nn.Module, device: torch.device) -> float:
    """``criterion`` of the predicted P(explored) ``p`` against ``labels``."""
    probs = torch.from_numpy(np.stack([1 - p, p], axis=1)).clamp_min(1e-7)
    return float(criterion(probs.log().to(device), torch.from_numpy(labels).to(device)).item())


def validation_losses(p: np.ndarray, split: SplitData, criterion: torch.nn.Module, device: torch.device,
                      select_sources: list[str] | None) -> tuple[float, dict[str, float]]:
    """The loss that selects the best model (over the val maps of ``select_sources``, or all of them when
    None) and each val source's own loss (``training.combine``'s ``source`` column)."""
    sources = np.asarray(row_sources(split.rows))
    per_source = {name: _loss(p[sources == name], split.labels[sources == name], criterion, device) for name in dict.fromkeys(sources)}
    chosen = np.ones(len(sources), dtype=bool) if select_sources is None else np.isin(sources, select_sources)
    return _loss(p[chosen], split.labels[chosen], criterion, device), per_source


def check_select_sources(select_sources: list[str] | None, split: SplitData, dataset: Path) -> None:
    """A ``select_sources`` entry that names no source of the val split is a config error, not an empty selection."""
    if select_sources is None:
        return
    known = sorted(set(row_sources(split.rows)))
    unknown = [name for name in select_sources if name not in known]
    if unknown or not select_sources:
        raise ConfigError(f"select_sources={list(select_sources)!r}: the val split of {dataset} has the sources {known} "
                          f"(manifest column 'source'); {unknown or 'an empty list'} selects no val map")


def _summary(dataset: Path, splits: dict[str, SplitData], rows: list[dict[str, str]]) -> dict[str, Any]:
    """What the checkpoint records about its data: manifest hash, and per split the image counts and buildings."""
    summary: dict[str, Any] = {}
    for name, split in splits.items():
        buildings = sorted({r["building"] for r in rows if r["split"] == name})
        kth = [b for b in buildings if b.startswith("kth")]
        summary[name] = {"images": len(split.labels), **split.counts(), "buildings": len(buildings), "kth_buildings": kth}
    manifest = dataset / "manifest.csv"
    return {"dataset": dataset.name, "manifest_sha256": hashlib.sha256(manifest.read_bytes()).hexdigest(), "splits": summary}


def _check_split(split: SplitData, dataset: Path) -> None:
    if len(split.labels) == 0:
        raise DatasetError(f"data set {dataset} has no {split.name!r} images (see manifest.csv)")
    missing = [name for name, count in split.counts().items() if count == 0]
    if missing and split.name == "train":
        raise DatasetError(f"data set {dataset}: split 'train' has no {missing[0]!r} image; both classes are needed")


@dataclass
class _Progress:
    """Where a training run stands: what the resume state saves and a rerun continues from."""

    epoch: int = 0
    step_in_epoch: int = 0
    global_step: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    best_loss: float = math.inf
    bad_epochs: int = 0
    stopped: bool = False

    @classmethod
    def resumed(cls, state: dict[str, Any]) -> _Progress:
        return cls(state.get("epoch", 0), state.get("step_in_epoch", 0), state.get("global_step", 0), state.get("history", []),
                   state.get("best_loss", math.inf), state.get("bad_epochs", 0), state.get("stopped", False))

    def fields(self, step_in_epoch: int) -> dict[str, Any]:
        """The resume-state fields, at ``step_in_epoch`` of the current epoch."""
        return _resume_fields(self.epoch, step_in_epoch, self.global_step, self.history, self.best_loss, self.bad_epochs, self.stopped)


@dataclass
class _Session:
    """The parts of one training run that its steps and epochs share."""

    cfg: dict[str, Any]
    device: torch.device
    dataset: Path
    out_dir: Path
    rows: list[dict[str, str]]
    splits: dict[str, SplitData]
    model: torch.nn.Module
    classifier: Classifier
    optimizer: torch.optim.Optimizer
    criterion: torch.nn.Module
    sampler: EpisodeBalancedSampler | None
    steps_per_epoch: int
    tracker: _Tracker
    teacher: torch.nn.Module | None = None
    taught: np.ndarray | None = None
    domain_head: torch.nn.Module | None = None
    domain_rows: np.ndarray | None = None

    @property
    def batch(self) -> int:
        return int(self.cfg["batch_size"])


def _set_up_torch(cfg: dict[str, Any]) -> torch.device:
    """Seed, threads and the device of a run, after its options are checked."""
    validate(cfg)
    torch.manual_seed(int(cfg["seed"]))
    configure_torch_threads(int(cfg["threads"]))
    # A barely trained B1 in eval mode drives activations into subnormal floats, which are slow on CPU.
    torch.set_flush_denormal(True)
    device = resolve_device(str(cfg["device"]))
    autocast(cfg, device)
    return device


def _load_data(cfg: dict[str, Any], dataset: Path) -> tuple[list[dict[str, str]], Any, dict[str, SplitData]]:
    """The manifest rows, the data set's label rule and the train, val and test splits as images."""
    rows = read_manifest(dataset)
    rule = label_rule(dataset) or LabelRule()
    distilled = [key for key in ("saliency_weight", "saliency_shape_weight") if float(cfg[key]) > 0]
    missing_bound = cfg["missing_heat_max_fraction"]
    if missing_bound is not None and not any(r.get("missing") for r in rows if r["split"] == "train"):
        raise DatasetError(f"missing_heat_max_fraction={missing_bound} needs missing maps, but no train row of {dataset / 'manifest.csv'} "
                           "names one (column 'missing', as training.generate writes with missing_maps=true)")
    if distilled and not any(reference_heat(r, missing_bound) for r in rows if r["split"] == "train"):
        raise DatasetError(f"{' and '.join(f'{key}={cfg[key]}' for key in distilled)} {'need' if len(distilled) > 1 else 'needs'} "
                           f"reference heat maps, but no train row of "
                           f"{dataset / 'manifest.csv'} names one (column 'saliency', as training.published writes); set them to 0")
    splits = {name: load_framed_split(dataset, rows, name, int(cfg["input_size"]), _render(cfg), cfg.get(f"max_{name}_images"),
                                      int(cfg["load_workers"]), heat=bool(distilled) and name == "train",
                                      missing_heat_max_fraction=missing_bound)
              for name in ("train", "val", "test")}
    for name in ("train", "val"):
        _check_split(splits[name], dataset)
    check_select_sources(_select_sources(cfg), splits["val"], dataset)
    return rows, rule, splits


def _render(cfg: dict[str, Any]) -> dict[str, Any]:
    """The checkpoint's ``render`` options from the config: how training frames its maps, and how the model reads them after."""
    return {"margin_fraction": float(cfg["margin_fraction"]), "interpolation": str(cfg["downscale"]),
            "speck_fraction": float(cfg["speck_fraction"])}


def _build_classifier(cfg: dict[str, Any], rule: Any, device: torch.device) -> tuple[torch.nn.Module, Classifier]:
    """A B1 (from ``pretrained`` weights when given) and the classifier around it, with the checkpoint metadata."""
    render = _render(cfg)
    output_stride = int(cfg["output_stride"])
    metadata = CheckpointMetadata(input_size=int(cfg["input_size"]), label_rule_version=rule.version, render=render,
                                  encoding=str(cfg["encoding"]), output_stride=output_stride)
    model = build_model(output_stride=output_stride).to(device)
    if cfg["pretrained"]:
        _load_pretrained(model, str(cfg["pretrained"]), bool(cfg["pretrained_head"]))
    # NHWC convolutions: 29 instead of 23 training images/s on the 2-core CPU (B1, 128 px, batch 16).
    model = model.to(memory_format=torch.channels_last)
    for parameter in model.features[: int(cfg["frozen_stages"])].parameters():
        parameter.requires_grad_(False)
    return model, Classifier(module=model, metadata=metadata, weights_sha256="")


def _sampler(cfg: dict[str, Any], train_split: SplitData) -> EpisodeBalancedSampler:
    """The episode-balanced batches of ``balance=episode``; a ``source_weights`` that does not fit the data is a config error."""
    weights = cfg.get("source_weights")
    try:
        return EpisodeBalancedSampler(train_split.rows, train_split.labels, float(cfg["late_weight"]),
                                      None if weights is None else {str(k): float(v) for k, v in weights.items()})
    except ValueError as error:
        raise ConfigError(str(error)) from None


def _session(cfg: dict[str, Any], device: torch.device, dataset: Path, out_dir: Path) -> tuple[_Session, dict[str, Any]]:
    """Data, model, optimiser, loss, batch sampling and tracking of a run, and its resume state (empty
    for a fresh run; the model and optimiser are loaded from it)."""
    rows, rule, splits = _load_data(cfg, dataset)
    model, classifier = _build_classifier(cfg, rule, device)
    train_split = splits["train"]
    trainable = [parameter for parameter in model.parameters() if parameter.requires_grad]
    optimizer = torch.optim.Adam(trainable, lr=float(cfg["lr"]), weight_decay=float(cfg["weight_decay"]))
    domain_head, domain_rows = _domain(cfg, train_split, dataset, device)
    if domain_head is not None:
        optimizer.add_param_group({"params": list(domain_head.parameters()), "lr": float(cfg["domain_lr"])})
    counts = np.bincount(train_split.labels, minlength=2).astype(np.float64)
    weights = counts.sum() / (2 * counts) if cfg["balance"] == "class_weights" else np.ones(2)
    episode = cfg["balance"] == "episode"
    sampler = _sampler(cfg, train_split) if episode else None
    criterion = torch.nn.CrossEntropyLoss(weight=torch.tensor(weights, dtype=torch.float32, device=device))
    steps_per_epoch = math.ceil(len(train_split.labels) / int(cfg["batch_size"]))
    if cfg["max_steps_per_epoch"]:
        steps_per_epoch = min(steps_per_epoch, int(cfg["max_steps_per_epoch"]))
    state = _load_resume(out_dir, model, optimizer, domain_head)
    tracker = _Tracker(cfg, out_dir, state.get("mlflow_run_id"))
    teacher, taught = _teacher(cfg, train_split, dataset, device)
    return _Session(cfg, device, dataset, out_dir, rows, splits, model, classifier, optimizer, criterion, sampler, steps_per_epoch,
                    tracker, teacher, taught, domain_head, domain_rows), state


def _domain(cfg: dict[str, Any], train_split: SplitData, dataset: Path,
            device: torch.device) -> tuple[torch.nn.Module | None, np.ndarray | None]:
    """The discriminator of ``domain_weight`` and which training rows are of ``domain_source`` (``training.domain``); None without it."""
    if float(cfg["domain_weight"]) == 0:
        return None, None
    return discriminator().to(device), source_mask(row_sources(train_split.rows), str(cfg["domain_source"]), str(dataset))


def _teacher(cfg: dict[str, Any], train_split: SplitData, dataset: Path,
             device: torch.device) -> tuple[torch.nn.Module | None, np.ndarray | None]:
    """The fixed network of ``teacher`` in eval mode and which training rows it reads (``training.teacher``); None without one."""
    if not cfg["teacher"]:
        return None, None
    sources = None if cfg["teacher_sources"] is None else [str(name) for name in cfg["teacher_sources"]]
    taught = teacher_mask(row_sources(train_split.rows), sources, str(dataset))
    teacher = build_model(output_stride=int(cfg["output_stride"])).to(device)
    _load_pretrained(teacher, str(cfg["teacher"]), keep_head=True, key="teacher")
    teacher = teacher.to(memory_format=torch.channels_last).eval()
    for parameter in teacher.parameters():
        parameter.requires_grad_(False)
    return teacher, taught


SHIPPED_MODELS = (Path(__file__).resolve().parent.parent / "explorekit" / "data").resolve()


def check_overwrite(cfg: dict[str, Any]) -> None:
    """Refuse, before any work, a ``checkpoint_out`` that exists unless ``overwrite=true``, or unless it lies in the
    run's own ``output_dir`` (where a resumed run rewrites it); the shipped models (``explorekit/data``) always
    need ``overwrite=true``."""
    target = Path(cfg["checkpoint_out"]).expanduser().resolve()
    if not target.exists() or cfg.get("overwrite", False):
        return
    own = target.is_relative_to(Path(cfg["output_dir"]).expanduser().resolve())
    if target.is_relative_to(SHIPPED_MODELS):
        raise ConfigError(f"checkpoint_out={cfg['checkpoint_out']} is a model shipped with explorekit; write the new one "
                          "elsewhere (the default is <output_dir>/termination_b1.pt), or add overwrite=true to replace it")
    if not own:
        raise ConfigError(f"checkpoint_out={cfg['checkpoint_out']} exists and lies outside output_dir={cfg['output_dir']}; "
                          "choose another file, or add overwrite=true to replace it")


def train(cfg: dict[str, Any]) -> Path | None:
    """Train (or resume) and write the checkpoint ``cfg['checkpoint_out']``; returns its path.

    ``max_minutes`` pauses the run where it is, mid-epoch: the resume state is saved, the best model so
    far is evaluated and written, and the same command continues from that step. ``None`` when the
    pause came before the first validation, so there is no model to write yet.
    """
    device = _set_up_torch(cfg)
    dataset = Path(cfg["dataset_dir"]).expanduser().resolve()
    out_dir = Path(cfg["output_dir"]).expanduser().resolve()
    check_overwrite(cfg)
    out_dir.mkdir(parents=True, exist_ok=True)
    session, state = _session(cfg, device, dataset, out_dir)
    progress = _Progress.resumed(state)
    # The budget counts this process's training time; a resumed run gets a fresh one.
    deadline = time.monotonic() + 60.0 * float(cfg["max_minutes"]) if cfg["max_minutes"] is not None else math.inf
    while progress.epoch < int(cfg["epochs"]) and not progress.stopped:
        running = state.get("running", [0.0, 0, 0]) if progress.step_in_epoch else [0.0, 0, 0]
        running, out_of_time = _train_epoch(session, progress, running, deadline)
        if out_of_time:
            print(f"max_minutes={cfg['max_minutes']} reached at step {progress.global_step}, inside epoch {progress.epoch + 1}: "
                  "stopping; rerun the same command to continue from here", flush=True)
            break
        _end_epoch(session, progress, running)
    if not (out_dir / BEST_FILE).is_file():
        print(f"no validated model yet, so no checkpoint was written; rerun the same command to continue from step {progress.global_step}",
              flush=True)
        return None
    session.model.load_state_dict(torch.load(out_dir / BEST_FILE, map_location=device, weights_only=True))
    return _finish(cfg, session.classifier, session.splits, session.rows, dataset, out_dir, progress.history, progress.global_step,
                   session.tracker, device)


def _train_step(session: _Session, idx: np.ndarray, step_rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One optimiser step on the batch ``idx``, augmented with ``step_rng``; returns the loss, the logits and the targets."""
    cfg, device, model, split = session.cfg, session.device, session.model, session.splits["train"]
    interpolation = str(cfg["downscale"])
    augmented = augment(split.images[idx], step_rng, float(cfg["zoom_probability"]), tuple(cfg["zoom_range"]),
                        interpolation in ("walls", "levels"), interpolation == "levels", None if split.heat is None else split.heat[idx],
                        float(cfg["artefact_probability"]), str(cfg["artefact_rays"]), float(cfg["zoom_thin_walls"]))
    images, heat = augmented if isinstance(augmented, tuple) else (augmented, None)
    targets = torch.from_numpy(split.labels[idx]).to(device)
    inputs = preprocess_batch(session.classifier, images, device).contiguous(memory_format=torch.channels_last)
    with autocast(cfg, device):
        features = model.features(inputs)
        logits = model.classifier(torch.flatten(model.avgpool(features), 1))
    loss = session.criterion(logits.float(), targets)
    used = None if session.taught is None else torch.from_numpy(session.taught[idx]).to(device)
    if session.teacher is not None and bool(used.any()):
        with torch.no_grad(), autocast(cfg, device):
            reference = session.teacher(inputs[used])
        loss = loss + float(cfg["teacher_weight"]) * teacher_loss(logits[used], reference)
    if session.domain_head is not None:
        of_source = torch.from_numpy(session.domain_rows[idx]).to(device)
        pooled = torch.flatten(model.avgpool(features), 1)
        loss = loss + domain_loss(session.domain_head, pooled, of_source, float(cfg["domain_weight"]))
    if heat is not None:
        cam = class_activation(features, model.classifier[-1].weight)
        loss = loss + float(cfg["saliency_weight"]) * distillation_loss(cam, heat, targets)
        loss = loss + float(cfg["saliency_shape_weight"]) * shape_loss(cam, heat, targets)
    session.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    session.optimizer.step()
    return loss, logits, targets


def _train_epoch(session: _Session, progress: _Progress, running: list[Any], deadline: float) -> tuple[list[Any], bool]:
    """The steps of the current epoch from ``progress.step_in_epoch`` on, saving the resume state every
    ``save_every_steps`` steps; stops early once ``deadline`` passes. Returns the running loss, hits and
    count, and whether it ran out of time."""
    from tqdm import tqdm

    cfg, batch, steps, first = session.cfg, session.batch, session.steps_per_epoch, progress.step_in_epoch
    order = np.random.default_rng([int(cfg["seed"]), progress.epoch]).permutation(len(session.splits["train"].labels))
    train_mode(session.model, str(cfg["batch_norm"]), int(cfg["frozen_stages"]))
    bar = tqdm(range(first, steps), desc=f"epoch {progress.epoch + 1}/{cfg['epochs']}", unit="step",
               disable=not cfg["progress"], initial=first, total=steps)
    t0 = time.perf_counter()
    out_of_time = False
    for step in bar:
        step_rng = np.random.default_rng([int(cfg["seed"]), progress.global_step])
        if session.sampler:
            idx = session.sampler.batch(batch, step_rng)
        else:
            idx = np.take(order, range(step * batch, (step + 1) * batch), mode="wrap")
        loss, logits, targets = _train_step(session, idx, step_rng)
        progress.global_step += 1
        running = [running[0] + float(loss.item()) * len(idx), running[1] + int((logits.argmax(1) == targets).sum()), running[2] + len(idx)]
        bar.set_postfix(loss=f"{running[0] / running[2]:.3f}", img_s=f"{(step + 1 - first) * batch / (time.perf_counter() - t0):.1f}")
        out_of_time = time.monotonic() > deadline and step + 1 < steps
        if progress.global_step % int(cfg["save_every_steps"]) == 0 or out_of_time:
            _save_resume(session.out_dir, session.model, session.optimizer,
                         {**progress.fields(step + 1), "running": running, "mlflow_run_id": session.tracker.run_id}, session.domain_head)
        if out_of_time:
            break
    return running, out_of_time


def train_mode(model: torch.nn.Module, batch_norm: str, frozen_stages: int = 0) -> torch.nn.Module:
    """``model`` in training mode; with ``batch_norm="frozen"`` its BatchNorms stay in eval mode, normalising with the
    statistics they were loaded with while their scale and shift still learn: at small batches (8 at 500 px) the
    batch statistics are noisy, and running statistics that follow them (momentum 0.1) forget the loaded ones.
    The first ``frozen_stages`` feature stages stay in eval mode whole, so their statistics stay as loaded too."""
    model.train()
    model.features[:frozen_stages].eval()
    if batch_norm == "frozen":
        for module in model.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                module.eval()
    return model


def _select_sources(cfg: dict[str, Any]) -> list[str] | None:
    return None if cfg["select_sources"] is None else [str(name) for name in cfg["select_sources"]]


def _end_epoch(session: _Session, progress: _Progress, running: list[Any]) -> None:
    """Validate, log the epoch, keep the best model (an interim checkpoint) or count towards early
    stopping, and save the resume state at the start of the next epoch."""
    cfg, device, classifier, val_split = session.cfg, session.device, session.classifier, session.splits["val"]
    val_p = predict(classifier, val_split.images, session.batch, device, autocast(cfg, device))
    val_loss, source_losses = validation_losses(val_p, val_split, session.criterion, device, _select_sources(cfg))
    train_mode(session.model, str(cfg["batch_norm"]), int(cfg["frozen_stages"]))
    record = {"epoch": progress.epoch + 1, "step": progress.global_step, "train_loss": running[0] / max(1, running[2]),
              "train_accuracy": running[1] / max(1, running[2]), "val_loss": val_loss,
              "val_accuracy": float(np.mean((val_p >= 0.5) == (val_split.labels == 1))),
              **{f"val_loss_{name}": loss for name, loss in source_losses.items()}}
    progress.history.append(record)
    session.tracker.log_epoch(record)
    # The operating point is chosen once training ends; until then accuracy is at P(explored) >= 0.5.
    print(json.dumps({**record, "val_accuracy_threshold": 0.5}), flush=True)
    if val_loss < progress.best_loss:
        progress.best_loss, progress.bad_epochs = val_loss, 0
        torch.save(session.model.state_dict(), session.out_dir / BEST_FILE)
        interim = {"steps": progress.global_step, "epochs": len(progress.history), "history": progress.history, "interim": True,
                   "val": binary_metrics(val_split.labels, val_p)}
        _write_checkpoint(cfg, classifier, _summary(session.dataset, session.splits, session.rows), interim)
    else:
        progress.bad_epochs += 1
        progress.stopped = progress.bad_epochs >= int(cfg["patience"])
    progress.epoch, progress.step_in_epoch = progress.epoch + 1, 0
    _save_resume(session.out_dir, session.model, session.optimizer, {**progress.fields(0), "mlflow_run_id": session.tracker.run_id},
                 session.domain_head)


def _finish(cfg, classifier, splits, rows, dataset, out_dir, history, global_step, tracker, device) -> Path:  # noqa: PLR0913
    """Set the operating point on val, evaluate on val and test, write the checkpoint, then the figures and MLflow."""
    metrics: dict[str, Any] = {"steps": global_step, "epochs": len(history), "history": history}
    if cfg["max_val_false_explored"] is not None:
        metrics["operating_point"] = _set_operating_point(cfg, classifier, splits["val"], device)
    probabilities = {}
    for name in ("val", "test"):
        split = splits[name]
        if len(split.labels):
            p = predict(classifier, split.images, int(cfg["batch_size"]), device, autocast(cfg, device))
            probabilities[name] = p
            metrics[name] = binary_metrics(split.labels, p)
    target = _write_checkpoint(cfg, classifier, _summary(dataset, splits, rows), metrics)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    figures = [plot_history(history, out_dir / "curves.png")]
    for name, p in probabilities.items():
        figures.append(plot_confusion(metrics[name]["confusion"], out_dir / f"{name}_confusion.png", f"{name} (n={len(p)})"))
        if len(set(splits[name].labels.tolist())) == 2:
            figures.extend(plot_roc_pr(splits[name].labels, p, out_dir, name))
    tracker.finish(metrics, figures + [dataset / "manifest.csv", target])
    print(f"checkpoint: {target}")
    for name in ("val", "test"):
        if name in metrics:
            m = metrics[name]
            print(f"  {name}: n={m['n']} accuracy={m['accuracy']:.4f} precision={m['precision']:.4f} recall={m['recall']:.4f} "
                  f"f1={m['f1']:.4f} false_explored_rate={m['false_explored_rate']:.4f}")
    return target


def _set_operating_point(cfg: dict[str, Any], classifier: Classifier, val: SplitData, device: torch.device) -> dict[str, float]:
    """Fold the lowest threshold with at most ``max_val_false_explored`` false-explored val maps of each
    source (the manifest's ``source`` column, one source when it has none) into the head."""
    if len(set(val.labels.tolist())) < 2:
        raise DatasetError(f"max_val_false_explored={cfg['max_val_false_explored']} needs val maps of both classes, "
                           f"the val split has {val.counts()}; set max_val_false_explored=null to keep P(explored) ≥ 0.5")
    z = logits(classifier, val.images, int(cfg["batch_size"]), device, autocast(cfg, device))
    margin, per_source = strictest_threshold(val.labels, (z[:, 1] - z[:, 0]).numpy(), row_sources(val.rows),
                                             float(cfg["max_val_false_explored"]))
    fold_margin(classifier.module, margin)
    return {"max_val_false_explored": float(cfg["max_val_false_explored"]), "logit_margin": margin,
            "val_threshold": float(torch.sigmoid(torch.tensor(margin))),
            "source_thresholds": {name: float(torch.sigmoid(torch.tensor(m))) for name, m in per_source.items()}}


def _write_checkpoint(cfg: dict[str, Any], classifier: Classifier, summary: dict[str, Any], metrics: dict[str, Any]) -> Path:
    """Write ``classifier``'s current weights (fp16 when configured) as the ``checkpoint_out`` file.

    Called after every improving epoch (``metrics['interim']`` True, validation metrics only) and at
    the end with the test metrics, so an interrupted run still leaves its best model.
    """
    metadata = CheckpointMetadata(
        input_size=classifier.metadata.input_size,
        label_rule_version=classifier.metadata.label_rule_version,
        training_data={**summary, "config": {k: v for k, v in cfg.items() if k != "mlflow"}},
        metrics=metrics,
        render=classifier.metadata.render,
        encoding=classifier.metadata.encoding,
        output_stride=classifier.metadata.output_stride,
    )
    model = copy.deepcopy(classifier.module).half() if cfg["fp16_weights"] else classifier.module
    return save_checkpoint(Path(cfg["checkpoint_out"]).expanduser().resolve(), model, metadata)


def _resume_fields(epoch, step_in_epoch, global_step, history, best_loss, bad_epochs, stopped) -> dict[str, Any]:  # noqa: PLR0913
    return {"epoch": epoch, "step_in_epoch": step_in_epoch, "global_step": global_step, "history": history,
            "best_loss": best_loss, "bad_epochs": bad_epochs, "stopped": stopped}


def _save_resume(out_dir: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer, fields: dict[str, Any],
                 domain_head: torch.nn.Module | None = None) -> None:
    tmp = out_dir / (RESUME_FILE + ".tmp")
    domain = {} if domain_head is None else {"domain_head": domain_head.state_dict()}
    torch.save({"model": model.state_dict(), "optimizer": optimizer.state_dict(), **domain, **fields}, tmp)
    tmp.replace(out_dir / RESUME_FILE)


def _load_resume(out_dir: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
                 domain_head: torch.nn.Module | None = None) -> dict[str, Any]:
    path = out_dir / RESUME_FILE
    if not path.is_file():
        return {}
    state = torch.load(path, map_location="cpu", weights_only=False)
    saved, trained = len(state["optimizer"]["param_groups"][0]["params"]), len(optimizer.param_groups[0]["params"])
    if saved != trained:
        raise ConfigError(f"resume state {path} trains {saved} parameter tensors and this run {trained}: frozen_stages "
                          "differs from the run that saved it; resume with its frozen_stages, or use a new output_dir")
    if ("domain_head" in state) != (domain_head is not None):
        raise ConfigError(f"resume state {path} was saved {'with' if 'domain_head' in state else 'without'} a domain discriminator "
                          "and this run has domain_weight " + ("0" if domain_head is None else "> 0") +
                          "; resume with the domain_weight of the run that saved it, or use a new output_dir")
    if domain_head is not None:
        domain_head.load_state_dict(state.pop("domain_head"))
    model.load_state_dict(state.pop("model"))
    optimizer.load_state_dict(state.pop("optimizer"))
    print(f"resuming from {path}: epoch {state['epoch']}, step {state['global_step']}", flush=True)
    return state


class _Tracker:
    """MLflow logging that never breaks training: a failure is reported once and logging stops."""

    def __init__(self, cfg: dict[str, Any], out_dir: Path, run_id: str | None) -> None:
        self.run_id = run_id
        self.enabled = bool(cfg["mlflow"]["enabled"])
        if not self.enabled:
            return
        try:
            import mlflow

            uri = cfg["mlflow"]["tracking_uri"] or f"sqlite:///{(Path.cwd() / 'mlflow.db').resolve()}"
            mlflow.set_tracking_uri(uri)
            mlflow.set_experiment(cfg["mlflow"]["experiment"])
            run = mlflow.start_run(run_id=run_id) if run_id else mlflow.start_run(run_name=out_dir.name)
            self.run_id = run.info.run_id
            if not run_id:
                mlflow.log_params({k: v for k, v in cfg.items() if not isinstance(v, dict)})
        except Exception as error:  # noqa: BLE001 - tracking must never stop training
            self._fail(error)

    def _fail(self, error: Exception) -> None:
        print(f"MLflow logging disabled: {type(error).__name__}: {error}", file=sys.stderr)
        self.enabled = False

    def log_epoch(self, record: dict[str, float]) -> None:
        if not self.enabled:
            return
        try:
            import mlflow

            mlflow.log_metrics({k: v for k, v in record.items() if k not in ("epoch", "step")}, step=int(record["epoch"]))
        except Exception as error:  # noqa: BLE001
            self._fail(error)

    def finish(self, metrics: dict[str, Any], artifacts: list[Path]) -> None:
        if not self.enabled:
            return
        try:
            import mlflow

            for split in ("val", "test"):
                if split in metrics:
                    mlflow.log_metrics({f"{split}_{k}": v for k, v in metrics[split].items() if isinstance(v, float) and math.isfinite(v)})
            for path in artifacts:
                mlflow.log_artifact(str(path))
            mlflow.end_run()
        except Exception as error:  # noqa: BLE001
            self._fail(error)


def main(argv: list[str] | None = None) -> int:
    """``python -m training.train [--config-name=NAME] [key=value ...]`` (``training/conf/train.yaml``)."""
    parsed = parse_args("training.train", "train", sys.argv[1:] if argv is None else argv)
    if parsed is None:
        return 0
    try:
        train(load_config(*parsed))
    except ConfigError as exc:
        print(f"training.train: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
