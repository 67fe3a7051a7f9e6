"""Class activation maps of the termination classifier, and the P(explored) of the same pass.

Two ways to a Grad-CAM heatmap of the ``not-explored`` class:

* ``fast_gradcam`` — forward only, by default through a frozen TorchScript copy of the features.
  When the target layer is the last feature block and the net ends in global average pooling →
  (dropout) → linear, d logit_c / d A_k(i, j) = g_k = w_{c,k} / (H·W) at every pixel, so Grad-CAM's channel
  weights are g_k and Grad-CAM equals CAM: ReLU(Σ_k w_{c,k} A_k / (H·W)). Grad-CAM++'s weights
  (Chattopadhay et al. 2018, eq. 19, as pytorch-grad-cam computes them) are then closed-form too:
  with a constant gradient, α_k = g_k² / (2 g_k² + g_k³ Σ_ij A_k(i, j) + ε) at every pixel, and the
  weight is H·W · ReLU(g_k) · α_k.
  ``normalise_like_library`` then scales and resizes the map exactly as pytorch-grad-cam does, so the two agree to float rounding.
* ``library_cam`` — pytorch-grad-cam's ``GradCAM`` or ``GradCAMPlusPlus`` (forward + backward) on
  any target layer.

Both return the heatmap in [0, 1] with P(explored) from the same forward pass.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import cv2
import numpy as np
import torch
import torchvision

from explorekit.nn.frozen_features import frozen_features
from explorekit.nn.model import EXPLORED, NOT_EXPLORED, Classifier
from explorekit.nn.saliency import SaliencyMap

DEFAULT_TARGET_LAYER = "features.-1"
# scale_cam_image's normalisation epsilon; matching it keeps the fast path equal to the library.
_LIBRARY_EPS = 1e-7
# GradCAMPlusPlus.get_cam_weights' epsilon in the denominator of α.
_LIBRARY_PLUSPLUS_EPS = 1e-6
# Float rounding may overshoot [0, 1] by this much; more than that is a bug, not rounding.
_RANGE_TOLERANCE = 1e-5

CamMethod = Literal["gradcam", "gradcam_pp"]
CAM_METHODS: tuple[CamMethod, ...] = ("gradcam", "gradcam_pp")


class CamError(ValueError):
    """A CAM request that cannot be honoured: unknown layer, ineligible fast path, NaN heatmap."""


@dataclass(frozen=True, eq=False)
class CamResult:
    """A heatmap in [0, 1] (input size), the logits and P(explored) of the same forward pass."""

    heat: np.ndarray
    logits: np.ndarray
    p_explored: float


@dataclass(frozen=True, eq=False)
class ClassifierSaliencyMap(SaliencyMap):
    """A saliency map computed from a termination classifier, tagged so its verdict can be shared.

    ``p_explored`` is the classifier's output on the grid whose ``grid_digest`` is recorded, by the
    weights with hash ``weights_sha256``. ``reused`` says that the heat (and areas) were kept from an
    earlier not-explored map, as the paper does once the classifier says explored.
    """

    weights_sha256: str = ""
    grid_digest: str = ""
    reused: bool = False

    @classmethod
    def tag(cls, base: SaliencyMap, *, weights_sha256: str, grid_digest: str, reused: bool = False) -> ClassifierSaliencyMap:
        """``base`` with the classifier tags added (its p_explored kept)."""
        values = {f.name: getattr(base, f.name) for f in fields(SaliencyMap)}
        return cls(**values, weights_sha256=weights_sha256, grid_digest=grid_digest, reused=reused)


def resolve_layer(model: torch.nn.Module, spec: str) -> torch.nn.Module:
    """The submodule named by a dotted path whose integer parts index containers, e.g. ``features.-1``."""
    module = model
    for part in spec.split("."):
        try:
            if part.lstrip("-").isdigit():
                module = module[int(part)]  # type: ignore[index]
            else:
                module = getattr(module, part)
        except (AttributeError, IndexError, TypeError, KeyError):
            raise CamError(f"target_layer={spec!r}: {type(model).__name__} has no submodule {part!r} there") from None
        if not isinstance(module, torch.nn.Module):
            raise CamError(f"target_layer={spec!r} names {type(module).__name__}, not a torch module")
    return module


def fast_path_problem(model: torch.nn.Module, layer: torch.nn.Module) -> str | None:
    """Why the forward-only CAM would differ from Grad-CAM on ``layer``, or ``None`` when it is exact."""
    if not isinstance(model, torchvision.models.EfficientNet):
        return f"{type(model).__name__} is not a torchvision EfficientNet (features → avgpool → classifier)"
    if layer is not model.features[-1]:
        return "the target layer is not the last feature block (model.features[-1])"
    pool = model.avgpool
    if not isinstance(pool, torch.nn.AdaptiveAvgPool2d) or pool.output_size not in (1, (1, 1)):
        return f"the pooling is {pool!r}, not global average pooling"
    head = list(model.classifier) if isinstance(model.classifier, torch.nn.Sequential) else [model.classifier]
    if not head or not isinstance(head[-1], torch.nn.Linear) or not all(isinstance(m, torch.nn.Dropout) for m in head[:-1]):
        return f"the classifier {model.classifier!r} is not (dropout →) linear"
    if model.training:
        return "the model is in training mode (dropout would make the logits random)"
    return None


def fast_gradcam(
    classifier: Classifier, input_tensor: torch.Tensor, target_class: int = NOT_EXPLORED, *, frozen: bool = True,
    method: CamMethod = "gradcam",
) -> CamResult:
    """Grad-CAM (or, with ``method="gradcam_pp"``, Grad-CAM++) of ``target_class`` on ``model.features[-1]``
    from one forward pass, no backward.

    ``frozen`` runs the features through the classifier's frozen TorchScript copy
    (``explorekit.nn.frozen_features``: BatchNorm folded, fused kernels), else through the eager module.
    Raises ``CamError`` when the network is not one where this equals the library's CAM.
    """
    _check_method(method)
    model = classifier.module
    problem = fast_path_problem(model, model.features[-1])
    if problem:
        raise CamError(f"the forward-only CAM is not exact here: {problem}; use impl=pytorch_grad_cam")
    features = frozen_features(classifier, input_tensor) if frozen else model.features
    with torch.inference_mode():
        activations = features(input_tensor)
        logits = model.classifier(torch.flatten(model.avgpool(activations), 1))
        linear = model.classifier[-1] if isinstance(model.classifier, torch.nn.Sequential) else model.classifier
        h, w = activations.shape[-2:]
        gradient = linear.weight[target_class] / (h * w)
        weights = gradient if method == "gradcam" else _plusplus_weights(gradient, activations[0], h * w)
        cam = torch.einsum("k,kij->ij", weights, activations[0]).clamp_min_(0).numpy()
    return _result(normalise_like_library(cam, tuple(input_tensor.shape[-2:])), logits)


def _check_method(method: str) -> None:
    if method not in CAM_METHODS:
        raise CamError(f"CAM method {method!r} is not one of {list(CAM_METHODS)}")


def _plusplus_weights(gradient: torch.Tensor, activations: torch.Tensor, cells: int) -> torch.Tensor:
    """Grad-CAM++'s channel weights for a gradient ``gradient`` (one value per channel) that is the same at every
    one of the ``cells`` pixels of ``activations`` (K, H, W), in pytorch-grad-cam's order of operations."""
    squared = gradient * gradient
    alpha = squared / (2 * squared + activations.sum(dim=(1, 2)) * (squared * gradient) + _LIBRARY_PLUSPLUS_EPS)
    alpha = torch.where(gradient != 0, alpha, torch.zeros_like(alpha))
    return cells * gradient.clamp_min(0) * alpha


def frozen_p_explored(classifier: Classifier, input_tensor: torch.Tensor) -> float:
    """P(explored) from the same frozen forward pass as ``fast_gradcam`` (the eager network where that path does not apply).

    The ``cnn`` criterion's own reading of a map: it then agrees with the P(explored) that a Grad-CAM
    saliency map of the same map carries, and costs what one CAM pass does.
    """
    model = classifier.module
    if fast_path_problem(model, model.features[-1]):
        with torch.inference_mode():
            logits = model(input_tensor)
    else:
        features = frozen_features(classifier, input_tensor)
        with torch.inference_mode():
            logits = model.classifier(torch.flatten(model.avgpool(features(input_tensor)), 1))
    return float(torch.softmax(logits.double(), dim=1)[0, EXPLORED])


def library_cam(
    classifier: Classifier,
    input_tensor: torch.Tensor,
    method: CamMethod = "gradcam",
    target_layer: str = DEFAULT_TARGET_LAYER,
    target_class: int = NOT_EXPLORED,
) -> CamResult:
    """pytorch-grad-cam's Grad-CAM or Grad-CAM++ of ``target_class`` on ``target_layer`` (forward + backward)."""
    from pytorch_grad_cam import GradCAM, GradCAMPlusPlus
    from pytorch_grad_cam.utils.model_targets import ClassifierOutputTarget

    _check_method(method)
    cam_classes = {"gradcam": GradCAM, "gradcam_pp": GradCAMPlusPlus}
    model = classifier.module
    layer = resolve_layer(model, target_layer)
    # Not ``with cam:``: the library's __exit__ swallows IndexError. Release its hooks ourselves so
    # the shared model carries no hooks into the next (fast-path) forward.
    cam = cam_classes[method](model=model, target_layers=[layer])
    try:
        heat = cam(input_tensor=input_tensor, targets=[ClassifierOutputTarget(target_class)])[0]
        logits = cam.outputs.detach()
    finally:
        cam.activations_and_grads.release()
        model.zero_grad(set_to_none=True)
    return _result(heat, logits)


def normalise_like_library(cam: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A raw class activation map → heatmap of ``size`` (rows, cols) in [0, 1], as pytorch-grad-cam does.

    ReLU, min-max to [0, 1] (``scale_cam_image``, ε = 1e-7), bilinear ``cv2.resize`` to the input
    size, then ReLU and min-max again (the library's layer aggregation).
    """
    once = _min_max(cam)
    return _min_max(cv2.resize(once, (size[1], size[0])))


def _min_max(cam: np.ndarray) -> np.ndarray:
    cam = np.maximum(cam.astype(np.float32), 0)
    cam = cam - np.min(cam)
    return (cam / (_LIBRARY_EPS + np.max(cam))).astype(np.float32)


def _result(heat: np.ndarray, logits: torch.Tensor) -> CamResult:
    heat = np.asarray(heat, dtype=np.float32)
    if not np.all(np.isfinite(heat)):
        raise CamError(
            f"the CAM holds {int(np.count_nonzero(~np.isfinite(heat)))} NaN/inf values "
            "(NaN weights or input in the classifier?)"
        )
    if heat.min() < -_RANGE_TOLERANCE or heat.max() > 1 + _RANGE_TOLERANCE:
        raise CamError(f"the CAM left [0, 1]: [{heat.min():.6g}, {heat.max():.6g}]")
    logits_np = logits.detach().cpu().numpy()[0].astype(np.float64)
    if not np.all(np.isfinite(logits_np)):
        raise CamError(f"the classifier produced non-finite logits {logits_np}")
    p = float(torch.softmax(torch.as_tensor(logits_np), dim=0)[EXPLORED])
    return CamResult(heat=np.clip(heat, 0.0, 1.0), logits=logits_np, p_explored=p)
