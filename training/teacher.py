"""Teacher distillation: a loss that keeps the student's reading of chosen sources close to a fixed model's.

A fine-tune that teaches one kind of map (the simulated snapshots) can unlearn another (the published
gmapping maps) even while those stay in the batches with their hard labels: the labels only say which
side of 0.5 a map falls, not how far, and the operating point depends on the whole ranking.
``training.train teacher=FILE teacher_weight=w`` adds ``w · KL(teacher ‖ student)`` over the batch samples
whose source is in ``teacher_sources``, where the teacher is the network of a weights file (as for
``pretrained=``) in eval mode, reading the same augmented images. With the teacher equal to the
starting weights, the loss is zero until the student moves, and then pulls back only the readings of
the named sources.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from explorekit.validation import ConfigError, check_range


def check_teacher(cfg: dict[str, Any]) -> None:
    """``teacher`` and ``teacher_weight`` come together; ``teacher_sources`` only with them, as null or a non-empty list."""
    check_range("teacher_weight", cfg["teacher_weight"], low=0.0, high=100.0)
    weighted, named = float(cfg["teacher_weight"]) > 0, bool(cfg["teacher"])
    if weighted and not named:
        raise ConfigError(f"teacher_weight={cfg['teacher_weight']} distils towards a teacher, but teacher is null; "
                          "give teacher= (a weights file, as for pretrained=) or set teacher_weight=0")
    if named and not weighted:
        raise ConfigError(f"teacher={cfg['teacher']!r} is read only with teacher_weight > 0; set one, or leave teacher null")
    sources = cfg["teacher_sources"]
    if sources is not None and not named:
        raise ConfigError(f"teacher_sources={sources!r} names what a teacher reads, but teacher is null; give teacher= "
                          "and teacher_weight=, or leave teacher_sources null")
    if sources is not None and (isinstance(sources, str) or not list(sources)):
        raise ConfigError(f"teacher_sources={sources!r} must be null (every training map) or a non-empty list of sources, "
                          "e.g. [published]")


def teacher_mask(sources: list[str], teacher_sources: list[str] | None, dataset: str) -> np.ndarray:
    """Which training rows the teacher reads: those of ``teacher_sources`` (every row when None).

    A named source that no training row has is a config error, not a loss that never applies.
    """
    names = np.asarray(sources)
    if teacher_sources is None:
        return np.ones(len(names), dtype=bool)
    unknown = sorted(set(teacher_sources) - set(sources))
    if unknown:
        raise ConfigError(f"teacher_sources={list(teacher_sources)!r}: the train split of {dataset} has the sources "
                          f"{sorted(set(sources))} (manifest column 'source'); {unknown} selects no training map")
    return np.isin(names, list(teacher_sources))


def teacher_loss(student: torch.Tensor, teacher: torch.Tensor) -> torch.Tensor:
    """Mean KL(softmax(teacher) ‖ softmax(student)) over the rows of two ``[N, 2]`` logit tensors of the same images."""
    log_student = torch.log_softmax(student.float(), dim=1)
    log_teacher = torch.log_softmax(teacher.float(), dim=1)
    return torch.nn.functional.kl_div(log_student, log_teacher, reduction="batchmean", log_target=True)
