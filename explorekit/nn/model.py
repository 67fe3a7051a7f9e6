"""The termination classifier: EfficientNet-B1 with a 2-class head, its checkpoint file and preprocessing.

Classes are ``("not-explored", "explored")`` in this order. A checkpoint is one ``torch.save`` file
holding the weights, their sha256 and the metadata that training and inference must agree on
(architecture, input size, class names, label-rule version, preprocessing, rendering, training
data summary, metrics). ``load_checkpoint`` refuses anything else with a ``CheckpointError``.

Preprocessing: the grey map image (uint8) becomes three channels in [0, 1] by the checkpoint's
``encoding`` (``explorekit.nn.input_encoding``: the grey value copied three times, or grey, frontier
and occupied masks), normalised with the ImageNet mean/std, the statistics of the pretrained
weights the paper fine-tuned; the values used are stored in the checkpoint, and inference reads
them from there.

``get_classifier`` caches one model per checkpoint file for the whole process, so the ``cnn``
termination criterion and the saliency providers share it. torch is imported lazily by callers:
importing this module imports torch, so import it only where a network is needed.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import pickle
import re
import time
import zipfile
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torchvision

from explorekit.nn.input_encoding import ENCODINGS, encode
from explorekit.nn.render import DEFAULT_INTERPOLATION, DEFAULT_MARGIN_M, DEFAULT_SIZE

if TYPE_CHECKING:
    from explorekit.engine.grid import OccupancyGrid
    from explorekit.nn.render import RenderedMap

ARCHITECTURE = "torchvision.efficientnet_b1"
CLASS_NAMES: tuple[str, str] = ("not-explored", "explored")
NOT_EXPLORED, EXPLORED = 0, 1
IMAGENET_MEAN: tuple[float, float, float] = (0.485, 0.456, 0.406)
IMAGENET_STD: tuple[float, float, float] = (0.229, 0.224, 0.225)
CHECKPOINT_FORMAT = "explorekit-termination-checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
OUTPUT_STRIDES: tuple[int, ...] = (32, 16)
# features[6] is B1's last downsampling stage (stride 16 → 32); its first block's depthwise conv strides.
_LAST_DOWNSAMPLING = 6
# B1's model.features: the stem, seven MBConv stages and the 1 × 1 convolution whose map is the CAM's.
FEATURE_STAGES = 9
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "data" / "termination_b1.pt"
TRAIN_HINT = "train one with `python -m training.train` (see training/MODEL_CARD.md) or select one with classifier.checkpoint=<path>"
THREADS_ENV = "EXPLOREKIT_TORCH_THREADS"
MAX_DEFAULT_THREADS = 8
_configured_threads: int | None = None


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupt, or not a compatible termination classifier."""


@dataclass(frozen=True)
class CheckpointMetadata:
    """What a checkpoint says about its model; everything inference needs to reproduce training.

    ``normalisation`` holds the per-channel ``mean`` and ``std`` applied after scaling to [0, 1];
    ``render`` holds the ``margin_m`` (or ``margin_fraction``), ``interpolation`` and ``speck_fraction``
    (``explorekit.nn.specks``; 0 when absent) used to draw the training images; ``encoding`` how the
    grey image becomes three channels (checkpoints from before it are ``grey``); ``output_stride`` the
    network's total stride, 32 for the plain B1 or 16 when its last downsampling is removed
    (``build_model``), which doubles the CAM grid at the same input.
    """

    architecture: str = ARCHITECTURE
    input_size: int = DEFAULT_SIZE
    class_names: tuple[str, ...] = CLASS_NAMES
    label_rule_version: str = "unlabelled"
    training_data: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    normalisation: dict[str, list[float]] = field(
        default_factory=lambda: {"mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)}
    )
    render: dict[str, Any] = field(default_factory=lambda: {"margin_m": DEFAULT_MARGIN_M, "interpolation": DEFAULT_INTERPOLATION})
    encoding: str = "grey"
    output_stride: int = 32

    def __post_init__(self) -> None:
        if self.output_stride not in OUTPUT_STRIDES:
            raise CheckpointError(f"checkpoint output_stride={self.output_stride!r} is not one of {OUTPUT_STRIDES}")
        if self.encoding not in ENCODINGS:
            raise CheckpointError(f"checkpoint encoding={self.encoding!r} is not one of {ENCODINGS}")
        if not isinstance(self.input_size, int) or not 32 <= self.input_size <= 4096:
            raise CheckpointError(f"checkpoint input_size={self.input_size!r} must be an integer in [32, 4096]")
        for key in ("mean", "std"):
            values = self.normalisation.get(key)
            if values is None or len(values) != 3:
                raise CheckpointError(f"checkpoint normalisation.{key} must hold 3 values, got {values!r}")
        if any(v <= 0 for v in self.normalisation["std"]):
            raise CheckpointError(f"checkpoint normalisation.std must be > 0, got {self.normalisation['std']}")


@dataclass(frozen=True, eq=False)
class Classifier:
    """A loaded termination classifier: the network in eval mode, its metadata and weight hash."""

    module: torch.nn.Module
    metadata: CheckpointMetadata
    weights_sha256: str
    path: Path | None = None

    @property
    def input_size(self) -> int:
        return self.metadata.input_size

    def preprocess(self, image: np.ndarray) -> torch.Tensor:
        """Grey uint8 image (input_size²) → encoded, normalised float tensor [1, 3, H, W]."""
        image = np.asarray(image)
        expected = (self.input_size, self.input_size)
        if image.dtype != np.uint8 or image.shape != expected:
            raise ValueError(
                f"classifier input must be a grey uint8 image of shape {expected}, got {image.dtype} {image.shape}"
            )
        return self.normalise(encode(torch.from_numpy(image).unsqueeze(0), self.metadata.encoding))

    def normalise(self, channels: torch.Tensor) -> torch.Tensor:
        """Encoded channels ``[N, 3, H, W]`` → network input, with the checkpoint's mean/std."""
        mean = torch.tensor(self.metadata.normalisation["mean"], dtype=torch.float32, device=channels.device).view(1, 3, 1, 1)
        std = torch.tensor(self.metadata.normalisation["std"], dtype=torch.float32, device=channels.device).view(1, 3, 1, 1)
        return (channels - mean) / std

    @property
    def cam_grid(self) -> int:
        """Cells per side of the last feature map, the resolution of its CAM before upsampling."""
        return math.ceil(self.input_size / self.metadata.output_stride)

    def render(self, known: OccupancyGrid) -> RenderedMap:
        """The model input of a known grid, drawn as this checkpoint's training images were."""
        from explorekit.nn.render import render_grid, render_options

        return render_grid(known, self.input_size, **render_options(self.metadata.render))

    def frame(self, grey: np.ndarray) -> RenderedMap:
        """The model input of an external grey map image (``render.frame_map_image``), with its pixel transform."""
        from explorekit.nn.render import frame_map_image, frame_options

        return frame_map_image(grey, self.input_size, **frame_options(self.metadata.render))

    def load_image(self, path: str | Path) -> np.ndarray:
        """A map image file brought to this model's input as its training images were (``render.load_map_image``)."""
        from explorekit.nn.render import read_map_image

        return self.frame(read_map_image(path)).image

    def p_explored(self, image: np.ndarray) -> float:
        """P(explored) for one map image, forward only."""
        with torch.inference_mode():
            logits = self.module(self.preprocess(image))
        return float(torch.softmax(logits, dim=1)[0, EXPLORED])


def build_model(num_classes: int = len(CLASS_NAMES), output_stride: int = 32) -> torch.nn.Module:
    """A freshly initialised EfficientNet-B1 (never downloads weights) with a ``num_classes`` head.

    ``output_stride=16`` sets the stride of the last downsampling stage to 1: the weights keep their
    shapes (a stride-32 state dict loads into it), and the last feature map, whose CAM is the
    saliency, has 16 × 16 cells at 256 px instead of 8 × 8.
    """
    if output_stride not in OUTPUT_STRIDES:
        raise ValueError(f"output_stride={output_stride!r} is not one of {OUTPUT_STRIDES}")
    model = torchvision.models.efficientnet_b1(weights=None, num_classes=num_classes)
    if output_stride == 16:
        depthwise = model.features[_LAST_DOWNSAMPLING][0].block[1][0]
        depthwise.stride = (1, 1)
    return model


def read_at(classifier: Classifier, input_size: int | None = None, output_stride: int | None = None) -> Classifier:
    """``classifier``'s weights, head included as stored, in a network read at ``input_size`` and ``output_stride``
    (each unchanged when ``None``), the metadata saying so: to measure or fine-tune a model at another resolution
    (FixRes) without copying its weights by hand; ``classifier`` itself when neither changes. Raises
    ``CheckpointError`` for a stride or size it cannot read."""
    metadata = replace(classifier.metadata, input_size=input_size or classifier.metadata.input_size,
                       output_stride=output_stride or classifier.metadata.output_stride)
    if metadata == classifier.metadata:
        return classifier
    model = build_model(len(metadata.class_names), metadata.output_stride)
    model.load_state_dict(classifier.module.state_dict(), strict=True)
    return Classifier(module=model.eval(), metadata=metadata, weights_sha256=classifier.weights_sha256, path=classifier.path)


def calibrate_batch_norm(model: torch.nn.Module, batches: torch.Tensor | Iterable[torch.Tensor]) -> torch.nn.Module:
    """Set every BatchNorm's running statistics to their average over ``batches`` (one input tensor, or an
    iterable of them); weights untouched, eval mode after. Only the BatchNorms run in training mode, so
    stochastic depth and dropout stay off and every input passes the whole network.

    An untrained EfficientNet keeps its initial statistics (mean 0, var 1) and its activations
    shrink to ~1e-13 through the blocks: CAMs fall below pytorch-grad-cam's ε and CPU arithmetic
    slows down. Tests and benchmarks calibrate on a few map images to stay in a realistic regime;
    ``training.recalibrate`` re-estimates a trained checkpoint's statistics on train images.
    """
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    momenta = [m.momentum for m in norms]
    model.eval()
    for norm in norms:
        norm.reset_running_stats()
        norm.momentum = None  # a cumulative average over every batch
        norm.train()
    try:
        with torch.no_grad():
            for batch in [batches] if isinstance(batches, torch.Tensor) else batches:
                model(batch)
    finally:
        for norm, momentum in zip(norms, momenta):
            norm.momentum = momentum
    return model.eval()


def weights_sha256(state_dict: dict[str, torch.Tensor]) -> str:
    """A sha256 over the names, dtypes, shapes and bytes of a state dict, in name order."""
    digest = hashlib.sha256()
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def save_checkpoint(path: str | Path, model: torch.nn.Module, metadata: CheckpointMetadata) -> Path:
    """Write ``model``'s weights and ``metadata`` as one checkpoint file (atomically) and return its path.

    ``metadata.training_data`` and ``metadata.metrics`` must hold plain Python values (str, numbers,
    lists, dicts): the file is read back with ``torch.load(weights_only=True)``.
    """
    path = Path(path)
    state_dict = {name: tensor.detach().cpu().clone() for name, tensor in model.state_dict().items()}
    payload = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "metadata": {**asdict(metadata), "class_names": list(metadata.class_names)},
        "weights_sha256": weights_sha256(state_dict),
        "state_dict": state_dict,
        "saved": {"time_unix": time.time(), "torch": str(torch.__version__), "torchvision": str(torchvision.__version__)},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path | None = None) -> Classifier:
    """Load and verify a checkpoint (``None`` → ``DEFAULT_CHECKPOINT``) into an eval-mode ``Classifier``.

    Raises ``CheckpointError`` for a missing file, a truncated or corrupt file, a weight hash that
    does not match, another architecture, other class names, or weights that do not fit B1.
    """
    path = Path(path) if path is not None else DEFAULT_CHECKPOINT
    if not path.is_file():
        raise CheckpointError(f"termination checkpoint {path} does not exist; {TRAIN_HINT}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        if "Weights only load failed" not in str(error):
            raise CheckpointError(f"termination checkpoint {path} is truncated or corrupt ({error}); {TRAIN_HINT}") from error
        found = re.search(r"GLOBAL (\S+)", str(error))
        raise CheckpointError(
            f"termination checkpoint {path} holds a Python object ({found.group(1) if found else 'unknown'}) "
            "besides tensors and plain data (str, numbers, lists, dicts); explorekit does not unpickle those"
        ) from error
    except (RuntimeError, EOFError, zipfile.BadZipFile, OSError, ValueError) as error:
        raise CheckpointError(
            f"termination checkpoint {path} is truncated or corrupt ({type(error).__name__}: {str(error)[:200]}); {TRAIN_HINT}"
        ) from error
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path} is not an explorekit termination checkpoint (no '{CHECKPOINT_FORMAT}' header; "
            f"a bare state dict or another tool's file?); {TRAIN_HINT}"
        )
    if payload.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path} has format_version {payload.get('format_version')!r}; "
            f"this explorekit reads version {CHECKPOINT_FORMAT_VERSION}"
        )
    metadata = _metadata(path, payload.get("metadata"))
    state_dict = payload.get("state_dict")
    if not isinstance(state_dict, dict):
        raise CheckpointError(f"checkpoint {path} holds no state_dict")
    digest = weights_sha256(state_dict)
    if digest != payload.get("weights_sha256"):
        raise CheckpointError(
            f"checkpoint {path} is corrupt: its weights hash to {digest[:16]}…, "
            f"the file records {str(payload.get('weights_sha256'))[:16]}…"
        )
    model = build_model(len(metadata.class_names), metadata.output_stride)
    try:
        model.load_state_dict(state_dict, strict=True)
    except RuntimeError as error:
        raise CheckpointError(
            f"checkpoint {path} says {ARCHITECTURE} but its weights do not fit that network: {str(error)[:300]}"
        ) from error
    return Classifier(module=model.eval(), metadata=metadata, weights_sha256=digest, path=path.resolve())


def _metadata(path: Path, raw: Any) -> CheckpointMetadata:
    if not isinstance(raw, dict):
        raise CheckpointError(f"checkpoint {path} holds no metadata dict")
    architecture = raw.get("architecture")
    if architecture != ARCHITECTURE:
        raise CheckpointError(f"checkpoint {path} is a {architecture!r} model; explorekit needs {ARCHITECTURE!r}; {TRAIN_HINT}")
    class_names = tuple(raw.get("class_names", ()))
    if class_names != CLASS_NAMES:
        raise CheckpointError(f"checkpoint {path} has classes {class_names}; explorekit needs {CLASS_NAMES} in this order")
    known = CheckpointMetadata.__dataclass_fields__
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise CheckpointError(f"checkpoint {path} has unknown metadata keys {unknown}")
    try:
        return CheckpointMetadata(**{**raw, "class_names": class_names})
    except TypeError as error:
        raise CheckpointError(f"checkpoint {path} has malformed metadata: {error}") from error


def configure_torch_threads(threads: int | None = None) -> int:
    """Set torch's intra-op thread count (and flush denormals to zero) and return the count.

    Denormal floats make x86 arithmetic up to 10× slower and carry no information for a classifier;
    flushing them keeps CAM time steady whatever the weights.

    ``threads`` wins, then the ``EXPLOREKIT_TORCH_THREADS`` environment variable, then
    ``min(os.cpu_count(), 8)``: beyond 8 threads one small-batch CNN forward gains little, and
    parallel sweep jobs should set fewer. The first ``get_classifier`` applies the default unless
    this was called before.
    """
    if threads is None and os.environ.get(THREADS_ENV):
        try:
            threads = int(os.environ[THREADS_ENV])
        except ValueError:
            raise ValueError(f"{THREADS_ENV}={os.environ[THREADS_ENV]!r} is not an integer") from None
    if threads is None:
        threads = min(os.cpu_count() or 1, MAX_DEFAULT_THREADS)
    if not 1 <= threads <= 1024:
        raise ValueError(f"torch threads={threads} is outside [1, 1024]")
    global _configured_threads
    torch.set_flush_denormal(True)
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
    _configured_threads = threads
    return threads


def get_classifier(path: str | Path | None = None) -> Classifier:
    """The process-wide shared ``Classifier`` for a checkpoint file (``None`` → ``DEFAULT_CHECKPOINT``).

    Cached per resolved path, size and modification time, so a rewritten file is reloaded.
    """
    path = Path(path) if path is not None else DEFAULT_CHECKPOINT
    if not path.is_file():
        raise CheckpointError(f"termination checkpoint {path} does not exist; {TRAIN_HINT}")
    stat = path.stat()
    return _cached_classifier(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=4)
def _cached_classifier(path: str, size: int, mtime_ns: int) -> Classifier:
    if _configured_threads is None:
        configure_torch_threads()
    return load_checkpoint(path)


def clear_classifier_cache() -> None:
    """Forget every shared classifier (tests, or to free memory)."""
    _cached_classifier.cache_clear()

