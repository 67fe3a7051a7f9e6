"""What a snapshot still misses, drawn in its image's frame: a reference heat for simulated snapshots.

The label rule (``training.labels``) compares each snapshot with its run's final map; the free cells of
the reachable area that the snapshot does not know yet are what it misses. ``draw_missing`` draws them
into the frame of the snapshot's image (255 where a pixel holds one, else 0), so that training can ask the
`not-explored` CAM of a nearly explored simulated snapshot to point at what is left
(``training.train``'s ``missing_heat_max_fraction``), as it asks the CAM of a published map to follow the
published classifier's Grad-CAM.
"""

from __future__ import annotations

import numpy as np

from explorekit.engine.transform import ImageTransform
from explorekit.nn.render import sample_in_frame

MISSING_FOLDER = "missing"


def draw_missing(missing: np.ndarray, transform: ImageTransform) -> np.ndarray:
    """The boolean cell mask ``missing`` in the image frame of ``transform``: 255 on every pixel that holds a
    missing cell's centre (or, when the image is larger than the crop, on the pixels over a missing cell)."""
    if transform.scale >= 1.0:
        return sample_in_frame(np.asarray(missing, dtype=np.uint8) * 255, transform, 0)
    out = np.zeros(transform.size, dtype=np.uint8)
    prow, pcol = transform.cells_to_pixels(*np.nonzero(missing))
    inside = (prow >= 0) & (prow < transform.size[0]) & (pcol >= 0) & (pcol < transform.size[1])
    out[prow[inside], pcol[inside]] = 255
    return out
