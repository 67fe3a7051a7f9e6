"""Saliency distillation: a loss that pulls our `not-explored` CAM towards a reference heat map.

The published collection holds, for every map, the Grad-CAM heat of the published classifier. Where a
manifest names such a heat (``saliency`` column), ``training.train saliency_weight`` adds
``saliency_weight · (1 − r)`` to the loss, where r is the Pearson correlation between our CAM (the
`not-explored` class activation map on the last feature grid, which is what Grad-CAM computes for a
GAP + linear head) and the reference heat averaged onto that grid. Only `not-explored` maps take part:
the strategy uses the saliency of maps that are not yet explored. Pearson is blind to scale and offset,
as Grad-CAM's min-max normalisation is, so the loss asks for the same layout, not the same values.

The layout alone leaves our heat broad: a CAM can correlate with the reference and still hold most of
the map above the saliency threshold θ, so its areas are large and few. ``saliency_shape_weight`` adds
``shape_loss``, the mean squared difference of the two heats after Grad-CAM's own min-max
normalisation, which is what θ is applied to: it asks for the reference's values where Pearson asks
only for its layout.
"""

from __future__ import annotations

import numpy as np
import torch

from explorekit.nn.model import NOT_EXPLORED

_EPS = 1e-8


def class_activation(features: torch.Tensor, head_weight: torch.Tensor) -> torch.Tensor:
    """ReLU(Σ_k w_k A_k): the `not-explored` CAM ``[N, h, w]`` of features ``[N, K, h, w]`` and head weights ``[2, K]``."""
    return torch.relu(torch.einsum("nkhw,k->nhw", features.float(), head_weight[NOT_EXPLORED].float()))


def distillation_loss(cam: torch.Tensor, heat: np.ndarray, labels: torch.Tensor) -> torch.Tensor:
    """Mean of 1 − Pearson(cam, heat on the CAM grid) over the `not-explored` samples whose heat is not flat; 0 if none."""
    target = _on_grid(heat, cam)
    a = cam.flatten(1) - cam.flatten(1).mean(dim=1, keepdim=True)
    b = target.flatten(1) - target.flatten(1).mean(dim=1, keepdim=True)
    used = (labels == NOT_EXPLORED) & (b.abs().sum(dim=1) > 0)
    if not bool(used.any()):
        return cam.sum() * 0.0
    r = (a * b).sum(dim=1) / torch.sqrt((a * a).sum(dim=1) * (b * b).sum(dim=1) + _EPS)
    return (1.0 - r[used]).mean()


def shape_loss(cam: torch.Tensor, heat: np.ndarray, labels: torch.Tensor) -> torch.Tensor:
    """Mean squared difference of the min-max-normalised CAM and reference heat on the CAM grid, over the
    `not-explored` samples whose heat and CAM are not flat; 0 if none."""
    ours, theirs = cam.flatten(1), _on_grid(heat, cam).flatten(1)
    used = (labels == NOT_EXPLORED) & (ours.amax(dim=1) > ours.amin(dim=1)) & (theirs.amax(dim=1) > theirs.amin(dim=1))
    ours, theirs = _min_max(ours), _min_max(theirs)
    if not bool(used.any()):
        return cam.sum() * 0.0
    return ((ours - theirs) ** 2).mean(dim=1)[used].mean()


def _on_grid(heat: np.ndarray, cam: torch.Tensor) -> torch.Tensor:
    """The reference heat ``[N, H, W]`` area-averaged onto the CAM's grid."""
    target = torch.from_numpy(np.ascontiguousarray(heat)).to(cam.device, torch.float32).unsqueeze(1)
    return torch.nn.functional.adaptive_avg_pool2d(target, cam.shape[-2:]).squeeze(1)


def _min_max(values: torch.Tensor) -> torch.Tensor:
    """Each row scaled to [0, 1] as pytorch-grad-cam's ``scale_cam_image`` does (minus the minimum, over the maximum)."""
    shifted = values - values.amin(dim=1, keepdim=True)
    return shifted / (shifted.amax(dim=1, keepdim=True) + _EPS)
