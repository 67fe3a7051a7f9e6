"""Issue 19, item 3: ``explorekit replay RUN_DIR`` animates a real run, one frame per logged decision, and
refuses a folder whose replay departs from its decision log."""

from __future__ import annotations

import json

import pytest
from PIL import Image

from explorekit.cli import main
from explorekit.config import compose
from explorekit.experiments.replay import ReplayError, replay
from explorekit.runner import run_episode


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay")
    cfg = compose(["map=kth_50052754", "strategy=ig", "tracking=none", "runner.max_decisions=8", "runner.progress=false",
                   "runner.overlay_every=0"])
    run_episode(cfg, folder)
    return folder


def test_the_animation_has_a_frame_per_logged_decision(run_dir, capsys):
    main(["replay", str(run_dir), "--every", "1"])
    assert f"replay written to {run_dir / 'replay.gif'}" in capsys.readouterr().out
    decisions = (run_dir / "decisions.jsonl").read_text().splitlines()
    with Image.open(run_dir / "replay.gif") as gif:
        assert gif.n_frames == len(decisions) == 8
        assert max(gif.size) >= 480
    every_third = replay(run_dir, run_dir / "thirds.gif", every=3)
    with Image.open(every_third) as gif:
        assert gif.n_frames == 3  # decisions 0, 3, 6


def test_a_replay_that_departs_from_the_log_is_refused(run_dir, tmp_path):
    copy = tmp_path / "run"
    copy.mkdir()
    (copy / "result.json").write_text((run_dir / "result.json").read_text())
    lines = [json.loads(line) for line in (run_dir / "decisions.jsonl").read_text().splitlines()]
    lines[5]["goal_cell"] = [0, 0]
    (copy / "decisions.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    with pytest.raises(ReplayError, match=r"departs from decisions.jsonl at decision 5 \(goal .* against the logged \[0, 0\]\)"):
        replay(copy)
    with pytest.raises(SystemExit) as stop:
        main(["replay", str(tmp_path)])
    assert stop.value.code == 2
