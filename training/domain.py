"""Domain-adversarial features: a fine-tune that keeps the published maps and the simulated ones apart only by label.

The network ranks both kinds of map well, but a simulated near-complete `not-explored` snapshot scores
higher than a published one: one threshold cannot serve both (``training/MODEL_CARD.md``, Limitations).
If the pooled features tell the two kinds apart, the head can give them different offsets. A small
discriminator learns to tell a published map from a simulated one from the pooled features, and the
gradient it sends back into the network is reversed and scaled by ``domain_weight`` (Ganin & Lempitsky
2015), so the features are trained to make that tell harder while the head keeps learning the label.
The discriminator lives only in training (and in the resume state); the checkpoint is the plain B1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from explorekit.validation import ConfigError, check_range

POOLED_FEATURES = 1280  # EfficientNet-B1's pooled feature width
HIDDEN = 256


class _ReverseGradient(torch.autograd.Function):
    """Identity forward; the gradient multiplied by ``-scale`` backward."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, scale: float) -> torch.Tensor:
        ctx.scale = scale
        return x.view_as(x)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        return -ctx.scale * grad, None


def reverse_gradient(x: torch.Tensor, scale: float) -> torch.Tensor:
    """``x`` unchanged, with its gradient reversed and scaled by ``scale`` on the way back."""
    return _ReverseGradient.apply(x, scale)


def discriminator() -> torch.nn.Module:
    """The logit that a map is of ``domain_source``, from a batch of pooled features ``[N, 1280]`` → ``[N]``."""
    return torch.nn.Sequential(torch.nn.Linear(POOLED_FEATURES, HIDDEN), torch.nn.ReLU(), torch.nn.Linear(HIDDEN, 1),
                               torch.nn.Flatten(0))


def domain_loss(head: torch.nn.Module, pooled: torch.Tensor, of_source: torch.Tensor, weight: float) -> torch.Tensor:
    """The discriminator's cross entropy on ``pooled`` (targets: ``of_source``, a bool ``[N]``: which maps are of
    ``domain_source``), its gradient into ``pooled`` reversed and scaled by ``weight``. Zero when the batch holds one
    kind only: there is nothing to tell apart."""
    if bool(of_source.all()) or not bool(of_source.any()):
        return pooled.new_zeros(())
    logit = head(reverse_gradient(pooled.float(), weight))
    return torch.nn.functional.binary_cross_entropy_with_logits(logit, of_source.float())


def source_mask(sources: Sequence[str], domain_source: str, dataset: str) -> np.ndarray:
    """Which training rows are of ``domain_source`` (``training.combine``'s ``source`` column); a source name that no
    row has, or a data set of one source only, is a config error: there would be no second kind to tell apart."""
    names = np.asarray(sources)
    mask = names == domain_source
    if not mask.any() or mask.all():
        raise ConfigError(f"domain_weight > 0 tells {domain_source!r} maps from the others, but the train split of {dataset} "
                          f"has the sources {sorted(set(names.tolist()))}; give domain_source one of them, with others beside it")
    return mask


def check_domain(cfg: dict[str, Any]) -> None:
    """``domain_weight`` in [0, 10] and ``domain_lr`` > 0; a weight above 0 needs ``domain_source``."""
    check_range("domain_weight", cfg["domain_weight"], low=0.0, high=10.0)
    check_range("domain_lr", cfg["domain_lr"], low=0.0, low_open=True)
    if float(cfg["domain_weight"]) > 0 and not cfg["domain_source"]:
        raise ConfigError(f"domain_weight={cfg['domain_weight']} needs domain_source (the source of one kind of map, e.g. published)")
