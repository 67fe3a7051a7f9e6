"""Where a checkpoint's false-explored snapshots of a generated split sit: by label-rule branch and coverage.

A generated data set's manifest says why each snapshot is labelled not-explored (``branch``: more than
the rule's share of the final free cells missing, ``missing_fraction``, or a missing cluster over the
rule's size, ``large_cluster``) and how much of the reachable area it covers. Joined with the
per-image probabilities ``training.evaluate`` writes, this tells whether a false-explored rate comes
from the near-complete snapshots at the rule's boundary or from maps that are plainly unfinished.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from training.data import read_manifest

NEAR_COMPLETE = 0.97


def false_explored_breakdown(probabilities_csv: Path, folder: Path, near_complete: float = NEAR_COMPLETE) -> dict[str, Any]:
    """Per label branch: the not-explored snapshots and how many read explored; and how many of those are ≥ ``near_complete`` covered.

    ``probabilities_csv`` is ``training.evaluate``'s ``probabilities.csv`` for ``folder``, a split folder
    of a generated data set whose ``manifest.csv`` is in the folder's parent. Raises ``ValueError``
    naming an image the manifest does not list.
    """
    rows = {row["path"]: row for row in read_manifest(folder.parent)}
    with probabilities_csv.open(newline="") as handle:
        scored = [(f"{folder.name}/{row['path']}", row) for row in csv.DictReader(handle)]
    unlisted = [path for path, _ in scored if path not in rows]
    if unlisted:
        raise ValueError(f"{probabilities_csv}: {len(unlisted)} image(s) not in {folder.parent / 'manifest.csv'}, e.g. {unlisted[0]}")
    by_branch: dict[str, dict[str, int]] = {}
    near = 0
    for path, row in scored:
        if row["true"] != "not-explored":
            continue
        counts = by_branch.setdefault(rows[path]["branch"], {"not_explored": 0, "read_explored": 0})
        counts["not_explored"] += 1
        if row["predicted"] == "explored":
            counts["read_explored"] += 1
            near += float(rows[path]["coverage"]) >= near_complete
    return {"by_branch": dict(sorted(by_branch.items())), "near_complete_coverage": near_complete, "read_explored_near_complete": near}
