"""The training pipeline end to end at tiny settings: generate → train → evaluate, resume, and bad inputs."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from cnn_fixtures import REAL_RUNS
from explorekit.nn.model import CheckpointMetadata, build_model, load_checkpoint, save_checkpoint
from explorekit.validation import ConfigError
from training.acceptance import measure, reading_at_bound, real_runs
from training.combine import combine
from training.conf_io import load_config
from training.data import DatasetError, load_framed_split
from training.domain import domain_loss, reverse_gradient
from training.evaluate import EvaluationError, evaluate_termination
from training.evaluate import main as evaluate_main
from training.generate import MANIFEST_FIELDS, generate
from training.heldout_errors import false_explored_breakdown
from training.labels import LABEL_RULE_VERSION, LabelRule
from training.readings import main as readings_main
from training.recalibrate import main as recalibrate_main
from training.refit import main as refit_main
from training.soup import main as soup_main
from training.teacher import teacher_mask
from training.train import preprocess_batch, train
from training.weights import main as weights_main
from training.weights import trained_head


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("dataset")
    generate(load_config("generate_tiny", [f"dataset_dir={folder}"]))
    return folder


def _train(dataset: Path, out: Path, *overrides: str) -> Path:
    return train(load_config("train_tiny", [f"dataset_dir={dataset}", f"output_dir={out}", f"checkpoint_out={out / 'ck.pt'}", *overrides]))


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("train")
    return out, _train(dataset, out)


def _rows(dataset: Path) -> list[dict[str, str]]:
    with (dataset / "manifest.csv").open() as handle:
        return list(csv.DictReader(handle))


def test_generate_writes_labelled_snapshots_and_manifest(dataset):
    rows = _rows(dataset)
    assert tuple(rows[0]) == MANIFEST_FIELDS
    assert {r["split"] for r in rows} == {"train", "val"}
    assert {r["label"] for r in rows} == {"explored", "not-explored"}
    for row in rows:
        folder = "EXPLORED" if row["label"] == "explored" else "NOT_EXPLORED"
        assert row["path"].startswith(f"{row['split']}/{folder}/")
        image = cv2.imread(str(dataset / row["path"]), cv2.IMREAD_UNCHANGED)
        assert image.shape == (64, 64) and image.dtype == np.uint8
    for building in {r["building"] for r in rows}:
        times = [float(r["time_s"]) for r in rows if r["building"] == building]
        assert times == sorted(times) and times[0] == 0.0
        last = [r for r in rows if r["building"] == building][-1]
        assert last["label"] == "explored" and last["branch"] == "identical"


def test_missing_maps_mark_what_each_not_explored_snapshot_still_misses(tmp_path):
    folder = tmp_path / "missing"
    generate(load_config("generate_tiny", [f"dataset_dir={folder}", "missing_maps=true"]))
    rows = _rows(folder)
    assert tuple(rows[0]) == (*MANIFEST_FIELDS, "missing")
    assert all(bool(r["missing"]) == (r["label"] == "not-explored") for r in rows)
    for row in (r for r in rows if r["missing"]):
        image = cv2.imread(str(folder / row["path"]), cv2.IMREAD_UNCHANGED)
        missing = cv2.imread(str(folder / row["missing"]), cv2.IMREAD_UNCHANGED)
        assert missing.shape == image.shape and set(np.unique(missing)) <= {0, 255}
        # a marked pixel holds a cell the snapshot does not know yet, so it is not wholly free (area averaging
        # rounds a pixel back to free only when that cell barely overlaps it)
        assert (missing > 0).any() and np.mean(image[missing > 0] < 254) >= 0.99
    run = [r for r in rows if r["missing"] and r["building"] == rows[0]["building"]]
    assert float(run[0]["missing_fraction"]) > float(run[-1]["missing_fraction"])
    heats = load_framed_split(folder, rows, "train", 64, {"margin_fraction": 0.1}, heat=True, missing_heat_max_fraction=1.0).heat
    assert heats is not None and heats.any()
    plain = load_framed_split(folder, rows, "train", 64, {"margin_fraction": 0.1}, heat=True).heat
    assert plain is not None and not plain.any()
    # trained towards, the missing maps change the weights that the label loss alone gives
    towards = load_checkpoint(_train(folder, tmp_path / "towards", "saliency_weight=1.0", "missing_heat_max_fraction=1.0"))
    alone = load_checkpoint(_train(folder, tmp_path / "alone"))
    assert towards.metadata.training_data["config"]["missing_heat_max_fraction"] == 1.0
    weights = [dict(c.module.named_parameters())["features.0.0.weight"] for c in (towards, alone)]
    assert not torch.equal(*weights)


def test_missing_heat_needs_missing_maps(dataset, tmp_path):
    with pytest.raises(DatasetError, match="missing_heat_max_fraction=0.05 needs missing maps.*missing_maps=true"):
        _train(dataset, tmp_path / "no_missing", "missing_heat_max_fraction=0.05", "saliency_weight=0.5")
    with pytest.raises(ConfigError, match="missing_heat_max_fraction=0.05 gives reference heat that only saliency_weight"):
        _train(dataset, tmp_path / "untrained", "missing_heat_max_fraction=0.05")
    with pytest.raises(ConfigError, match="missing_heat_max_fraction"):
        _train(dataset, tmp_path / "bad_bound", "missing_heat_max_fraction=2.0", "saliency_weight=0.5")


def test_generate_rerun_skips_finished_episodes(dataset):
    before = {p: p.stat().st_mtime_ns for p in dataset.glob("*/*/*.png")}
    generate(load_config("generate_tiny", [f"dataset_dir={dataset}"]))
    after = {p: p.stat().st_mtime_ns for p in dataset.glob("*/*/*.png")}
    assert before == after


def test_trained_checkpoint_is_read_by_evaluate(trained, dataset, tmp_path, capsys):
    _, checkpoint = trained
    classifier = load_checkpoint(checkpoint)
    meta = classifier.metadata
    assert meta.input_size == 64 and meta.label_rule_version == LABEL_RULE_VERSION
    assert meta.training_data["splits"]["train"]["images"] > 0 and meta.metrics["steps"] == 2
    assert meta.encoding == "frontier"
    point = meta.metrics["operating_point"]
    assert point["max_val_false_explored"] == 0.01 and 0.0 < point["val_threshold"] < 1.0
    assert point["source_thresholds"] == {"all": point["val_threshold"]}  # a generated data set has no source column
    assert meta.metrics["val"]["false_explored_rate"] <= 0.01
    report = evaluate_termination(dataset / "val", checkpoint, tmp_path)
    n_val = sum(r["split"] == "val" for r in _rows(dataset))
    assert report.metrics["n"] == n_val and report.confusion_png.is_file()
    with report.probabilities_csv.open() as handle:
        probabilities = list(csv.DictReader(handle))
    assert len(probabilities) == n_val and all(0.0 <= float(r["p_explored"]) <= 1.0 for r in probabilities)
    assert evaluate_main([str(dataset / "val"), "--checkpoint", str(checkpoint), "--out", str(tmp_path / "cli")]) == 0
    assert "accuracy=" in capsys.readouterr().out


def test_false_explored_breakdown_accounts_for_every_not_explored_snapshot(trained, dataset, tmp_path):
    _, checkpoint = trained
    report = evaluate_termination(dataset / "val", checkpoint, tmp_path, threshold=0.2)
    breakdown = false_explored_breakdown(report.probabilities_csv, dataset / "val", near_complete=0.0)
    val = [r for r in _rows(dataset) if r["split"] == "val" and r["label"] == "not-explored"]
    branches = breakdown["by_branch"]
    expected = {branch: sum(r["branch"] == branch for r in val) for branch in {r["branch"] for r in val}}
    assert {branch: counts["not_explored"] for branch, counts in branches.items()} == expected
    read_explored = sum(c["read_explored"] for c in branches.values())
    assert read_explored == round(report.metrics["false_explored_rate"] * len(val))
    assert breakdown["read_explored_near_complete"] == read_explored > 0
    stray = tmp_path / "stray.csv"
    stray.write_text(report.probabilities_csv.read_text() + "NOT_EXPLORED/not_generated.png,not-explored,0.9,explored\n")
    with pytest.raises(ValueError, match="not_generated.png"):
        false_explored_breakdown(stray, dataset / "val")


def test_the_reading_at_a_false_explored_bound_takes_the_lowest_threshold_that_meets_it(trained, dataset, tmp_path):
    _, checkpoint = trained
    report = evaluate_termination(dataset / "val", checkpoint, tmp_path)
    with report.probabilities_csv.open() as handle:
        rows = list(csv.DictReader(handle))
    p = np.array([float(r["p_explored"]) for r in rows])
    explored = np.array([r["true"] == "explored" for r in rows])
    assert explored.any() and (~explored).any()
    for bound in (0.0, 0.03, 0.5):
        reading = reading_at_bound(report.probabilities_csv, bound)
        called = p >= reading["p_explored_threshold"]
        assert reading["max_false_explored"] == bound and reading["n"] == len(rows)
        assert reading["false_explored_rate"] == pytest.approx(np.mean(called[~explored])) and reading["false_explored_rate"] <= bound
        assert reading["recall"] == pytest.approx(np.mean(called[explored]))
        negatives = p[~explored]
        if (negatives < reading["p_explored_threshold"]).any():  # any lower threshold calls too many of them explored
            next_lower = negatives[negatives < reading["p_explored_threshold"]].max()
            assert np.mean(negatives >= next_lower) > bound


def test_acceptance_reads_held_out_snapshots_against_their_own_labels_and_names_both_rules(trained, dataset, tmp_path):
    _, checkpoint = trained
    linear = LabelRule(downscale="linear").version
    classifier = load_checkpoint(checkpoint)
    relabelled = save_checkpoint(tmp_path / "linear.pt", classifier.module,
                                 replace(classifier.metadata, label_rule_version=linear))
    report = measure(relabelled, None, None, dataset / "val", tmp_path / "acceptance")
    assert report["checkpoint_label_rule"] == linear and report["heldout"]["label_rule"] == LABEL_RULE_VERSION
    same = evaluate_termination(dataset / "val", checkpoint, tmp_path / "evaluate").metrics
    assert report["heldout"]["n"] == same["n"] and report["heldout"]["accuracy"] == pytest.approx(same["accuracy"])
    assert json.loads((tmp_path / "acceptance" / "acceptance.json").read_text())["heldout"]["label_rule"] == LABEL_RULE_VERSION
    bare = tmp_path / "bare" / "val"
    shutil.copytree(dataset / "val", bare)
    assert measure(checkpoint, None, None, bare, tmp_path / "bare_acceptance")["heldout"]["label_rule"] is None


def test_resume_continues_to_the_same_step_count(trained, dataset, tmp_path, capsys):
    out, _ = trained
    resumed = tmp_path / "resumed"
    shutil.copytree(out, resumed)
    checkpoint = _train(dataset, resumed, "epochs=2")
    assert "resuming from" in capsys.readouterr().out
    metrics = load_checkpoint(checkpoint).metadata.metrics
    assert metrics["steps"] == 4 and [h["epoch"] for h in metrics["history"]] == [1, 2]


def test_bad_inputs_get_clear_errors(trained, dataset, tmp_path):
    _, checkpoint = trained
    with pytest.raises(EvaluationError, match="holds no map image"):
        evaluate_termination(tmp_path, checkpoint)
    one_class = tmp_path / "one"
    shutil.copytree(dataset / "val" / "EXPLORED", one_class / "EXPLORED")
    partial = evaluate_termination(one_class, checkpoint, tmp_path / "one-out").metrics
    assert partial["precision"] is None and partial["not_computable"]["false_explored_rate"] == "NOT_EXPLORED/ images"
    corrupt = tmp_path / "corrupt"
    shutil.copytree(dataset / "val", corrupt)
    (corrupt / "NOT_EXPLORED" / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    with pytest.raises(EvaluationError, match="broken.png"):
        evaluate_termination(corrupt, checkpoint)
    other = save_checkpoint(tmp_path / "other.pt", build_model(), CheckpointMetadata(input_size=64, label_rule_version="someone-else-v3"))
    with pytest.raises(EvaluationError, match="label rule 'someone-else-v3'"):
        evaluate_termination(dataset / "val", other)
    assert evaluate_main([str(tmp_path / "empty-does-not-exist"), "--checkpoint", str(checkpoint)]) == 2
    with pytest.raises(DatasetError, match="no manifest.csv"):
        _train(tmp_path / "nothing", tmp_path / "t1")
    lonely = tmp_path / "lonely"
    shutil.copytree(dataset, lonely)
    rows = [r for r in _rows(lonely) if not (r["split"] == "train" and r["label"] == "explored")]
    with (lonely / "manifest.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=MANIFEST_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    with pytest.raises(DatasetError, match="no 'explored' image"):
        _train(lonely, tmp_path / "t2")
    with pytest.raises(DatasetError, match="saliency_shape_weight=1.0 needs reference heat maps"):
        _train(dataset, tmp_path / "t3", "saliency_shape_weight=1.0")
    with pytest.raises(ConfigError, match="saliency_shape_weight"):
        _train(dataset, tmp_path / "t4", "saliency_shape_weight=-1.0")


def test_time_budget_pauses_mid_epoch_and_the_same_command_continues(dataset, tmp_path, capsys):
    out = tmp_path / "budget"
    assert _train(dataset, out, "epochs=2", "max_minutes=1e-6", "load_workers=3") is None
    assert "reached at step 1, inside epoch 1" in capsys.readouterr().out
    paused_at = _train(dataset, out, "epochs=2", "max_minutes=1e-6", "load_workers=3")  # step 2 ends epoch 1; step 3 pauses
    paused = load_checkpoint(paused_at).metadata.metrics
    assert paused["steps"] == 3 and len(paused["history"]) == 1 and paused["val"]["n"] > 0
    finished = load_checkpoint(_train(dataset, out, "epochs=2", "load_workers=3")).metadata.metrics
    assert finished["steps"] == 4 and [h["step"] for h in finished["history"]] == [2, 4]


def test_gpu_options_are_checked_on_a_cpu(dataset, tmp_path):
    with pytest.raises(ConfigError, match="amp='bf16' needs device=cuda"):
        _train(dataset, tmp_path / "bf16", "amp=bf16", "device=cpu")
    with pytest.raises(ConfigError, match="max_minutes"):
        _train(dataset, tmp_path / "zero", "max_minutes=0")
    with pytest.raises(ConfigError, match="artefact_rays"):
        _train(dataset, tmp_path / "rays", "artefact_rays=beams")
    with pytest.raises(ConfigError, match="zoom_thin_walls"):
        _train(dataset, tmp_path / "thin", "zoom_thin_walls=1.5")
    with pytest.raises(ConfigError, match="speck_fraction"):
        _train(dataset, tmp_path / "specks", "speck_fraction=0.01")


def test_batched_preprocessing_equals_the_classifier_s_own(trained, dataset):
    _, checkpoint = trained
    classifier = load_checkpoint(checkpoint)
    images = np.stack([classifier.load_image(dataset / r["path"]) for r in _rows(dataset)[:5]])
    expected = torch.cat([classifier.preprocess(image) for image in images])
    assert torch.equal(preprocess_batch(classifier, images, torch.device("cpu")), expected)


def test_episode_balanced_training_draws_other_batches_and_is_recorded(dataset, tmp_path):
    episode = load_checkpoint(_train(dataset, tmp_path / "episode", "balance=episode", "late_weight=5"))
    plain = load_checkpoint(_train(dataset, tmp_path / "plain", "balance=none"))
    config = episode.metadata.training_data["config"]
    assert (config["balance"], config["late_weight"]) == ("episode", 5)
    # same seed, same unweighted loss: only the batches differ
    weights = [dict(c.module.named_parameters())["classifier.1.weight"] for c in (episode, plain)]
    assert not torch.equal(*weights)
    with pytest.raises(ConfigError, match="balance"):
        _train(dataset, tmp_path / "bogus", "balance=by_room")


def test_a_stage_continues_from_an_earlier_one_with_its_head_or_a_fresh_one(trained, dataset, tmp_path):
    out, _ = trained
    earlier = torch.load(out / "best_weights.pt", weights_only=True)
    frozen = "lr=1e-12"  # Adam moves each weight by about lr per step: the loaded weights stay as they were
    kept = load_checkpoint(_train(dataset, tmp_path / "kept", f"pretrained={out / 'best_weights.pt'}", "pretrained_head=true", frozen))
    fresh = load_checkpoint(_train(dataset, tmp_path / "fresh", f"pretrained={out / 'best_weights.pt'}", frozen))
    for name in ("classifier.1.weight", "features.0.0.weight"):
        torch.testing.assert_close(kept.module.state_dict()[name], earlier[name], atol=1e-6, rtol=0)
    torch.testing.assert_close(fresh.module.state_dict()["features.0.0.weight"], earlier["features.0.0.weight"], atol=1e-6, rtol=0)
    # the fresh head is the seed's initial one, which the earlier run's two steps moved by about 1e-4
    assert not torch.allclose(fresh.module.state_dict()["classifier.1.weight"], earlier["classifier.1.weight"], atol=1e-5, rtol=0)
    headless = tmp_path / "headless.pt"
    torch.save({k: v for k, v in earlier.items() if not k.startswith("classifier.")}, headless)
    with pytest.raises(ConfigError, match="pretrained_head=true but pretrained=.* has no 2-class head"):
        _train(dataset, tmp_path / "headless", f"pretrained={headless}", "pretrained_head=true")


def test_a_checkpoints_weights_come_out_as_trained_for_the_next_stage(trained, dataset, tmp_path, capsys):
    _, checkpoint = trained
    strict = tmp_path / "strict.pt"
    assert refit_main([str(checkpoint), str(dataset), "--max-val-false-explored", "0", "--out", str(strict)]) == 0
    margin = load_checkpoint(strict).metadata.metrics["operating_point"]["logit_margin"]
    assert margin != 0.0
    out = tmp_path / "weights.pt"
    assert weights_main([str(strict), "--out", str(out)]) == 0
    assert "taken out of the head" in capsys.readouterr().out
    state = torch.load(out, weights_only=True)
    assert {tensor.dtype for tensor in state.values()} == {torch.float32}
    # the refit's point and training's own are both taken out: the head training left, not the refit's
    stored = load_checkpoint(strict).module.state_dict()
    as_trained = trained_head(load_checkpoint(checkpoint))
    torch.testing.assert_close(state["classifier.1.bias"], as_trained["classifier.1.bias"], atol=2e-3, rtol=0)
    assert not torch.allclose(state["classifier.1.bias"], stored["classifier.1.bias"].float(), atol=2e-3, rtol=0)
    # the next stage starts from exactly those weights
    following = load_checkpoint(_train(dataset, tmp_path / "next", f"pretrained={out}", "pretrained_head=true", "lr=1e-12"))
    for name in ("classifier.1.weight", "features.0.0.weight"):
        torch.testing.assert_close(trained_head(following)[name], state[name], atol=2e-3, rtol=0)
    assert weights_main([str(strict), "--out", str(strict)]) == 2
    assert "is the checkpoint itself" in capsys.readouterr().err
    assert weights_main([str(tmp_path / "absent.pt"), "--out", str(tmp_path / "w.pt")]) == 2
    assert "absent.pt" in capsys.readouterr().err


def test_frozen_batch_norm_keeps_the_loaded_statistics_while_the_weights_learn(trained, dataset, tmp_path):
    out, _ = trained
    earlier = torch.load(out / "best_weights.pt", weights_only=True)
    start = (f"pretrained={out / 'best_weights.pt'}", "pretrained_head=true", "lr=1e-3")
    frozen = load_checkpoint(_train(dataset, tmp_path / "frozen", *start, "batch_norm=frozen")).module.state_dict()
    followed = load_checkpoint(_train(dataset, tmp_path / "followed", *start)).module.state_dict()
    stats = [name for name in earlier if name.endswith(("running_mean", "running_var"))]
    assert stats and all(torch.equal(frozen[name], earlier[name]) for name in stats)
    assert not all(torch.equal(followed[name], earlier[name]) for name in stats)
    for learnt in ("classifier.1.weight", "features.8.1.weight"):  # the head, and the last BatchNorm's scale
        assert not torch.allclose(frozen[learnt], earlier[learnt], atol=1e-4, rtol=0)
    with pytest.raises(ConfigError, match="batch_norm"):
        _train(dataset, tmp_path / "bad", "batch_norm=fixed")


def test_frozen_stages_keep_the_first_feature_stages_as_loaded_while_the_later_ones_learn(trained, dataset, tmp_path):
    out, _ = trained
    earlier = torch.load(out / "best_weights.pt", weights_only=True)
    start = (f"pretrained={out / 'best_weights.pt'}", "pretrained_head=true", "lr=1e-3")
    _train(dataset, tmp_path / "frozen", *start, "frozen_stages=6")
    after = torch.load(tmp_path / "frozen" / "best_weights.pt", weights_only=True)
    kept = [name for name in earlier if name.startswith(tuple(f"features.{stage}." for stage in range(6)))]
    assert kept and any(name.endswith("running_var") for name in kept)
    assert all(torch.equal(after[name], earlier[name]) for name in kept)
    for learnt in ("features.6.0.block.0.0.weight", "features.8.1.running_var", "classifier.1.weight"):
        assert not torch.allclose(after[learnt], earlier[learnt], atol=1e-5, rtol=0)
    with pytest.raises(ConfigError, match="frozen_stages differs from the run that saved it"):
        _train(dataset, tmp_path / "frozen", *start, "frozen_stages=4")
    with pytest.raises(ConfigError, match="frozen_stages=2 .*pretrained is null"):
        _train(dataset, tmp_path / "fresh", "frozen_stages=2")
    with pytest.raises(ConfigError, match="frozen_stages"):
        _train(dataset, tmp_path / "all", *start, "frozen_stages=9")


def _kl_to(run: Path, start: dict[str, torch.Tensor], dataset: Path) -> float:
    """Mean KL(start ‖ trained) of the two networks' readings of the train images, both in eval mode, framed and
    encoded as the run's checkpoint says (its best weights: the checkpoint itself has the operating point folded in)."""
    classifier = load_checkpoint(run / "ck.pt")
    meta = classifier.metadata
    images = load_framed_split(dataset, _rows(dataset), "train", meta.input_size, meta.render).images
    x = preprocess_batch(classifier, images, torch.device("cpu"))
    readings = []
    for state in (start, torch.load(run / "best_weights.pt", weights_only=True)):
        net = build_model(output_stride=meta.output_stride)
        net.load_state_dict(state)
        with torch.no_grad():
            readings.append(torch.log_softmax(net.eval()(x), dim=1))
    return float(torch.nn.functional.kl_div(readings[1], readings[0], reduction="batchmean", log_target=True))


def test_a_teacher_keeps_the_fine_tune_reading_as_it_did(trained, dataset, tmp_path):
    out, _ = trained
    start_file = out / "best_weights.pt"
    start = torch.load(start_file, weights_only=True)
    run = (f"pretrained={start_file}", "pretrained_head=true", "lr=3e-3", "max_steps_per_epoch=6")
    _train(dataset, tmp_path / "free", *run)
    _train(dataset, tmp_path / "taught", *run, f"teacher={start_file}", "teacher_weight=50")
    free, taught = (_kl_to(tmp_path / name, start, dataset) for name in ("free", "taught"))
    assert free > 1e-3 and taught < 0.5 * free
    with pytest.raises(ConfigError, match="teacher_weight=1.0 .*teacher is null"):
        _train(dataset, tmp_path / "bad", *run, "teacher_weight=1.0")
    with pytest.raises(ConfigError, match="teacher=.* only with teacher_weight > 0"):
        _train(dataset, tmp_path / "bad", *run, f"teacher={start_file}")
    with pytest.raises(ConfigError, match=r"teacher_sources=\['published'\].*selects no training map"):
        _train(dataset, tmp_path / "bad", *run, f"teacher={start_file}", "teacher_weight=1", "teacher_sources=[published]")
    with pytest.raises(ConfigError, match=r"teacher_sources=\['published'\] names what a teacher reads, but teacher is null"):
        _train(dataset, tmp_path / "bad", *run, "teacher_sources=[published]")
    with pytest.raises(ConfigError, match="teacher=.*is not a file"):
        _train(dataset, tmp_path / "bad", *run, f"teacher={tmp_path / 'none.pt'}", "teacher_weight=1")


def test_the_teacher_reads_only_the_named_sources():
    sources = ["published", "sim9m", "published", "simcleanm"]
    assert teacher_mask(sources, ["published"], "mixed").tolist() == [True, False, True, False]
    assert teacher_mask(sources, None, "mixed").all()
    with pytest.raises(ConfigError, match=r"\['sim9c'\] selects no training map"):
        teacher_mask(sources, ["published", "sim9c"], "mixed")


def test_the_best_model_is_chosen_on_the_named_val_sources(dataset, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(dataset, other)
    rows = [r for r in _rows(other) if r["split"] == "train" or r["label"] == "not-explored"]
    with (other / "manifest.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    combine(tmp_path / "mixed", [dataset, other])
    run = (tmp_path / "mixed", tmp_path / "run", "max_val_images=null")
    record = load_checkpoint(_train(*run, "select_sources=[other]")).metadata.metrics["history"][0]
    assert {k for k in record if k.startswith("val_loss_")} == {f"val_loss_{dataset.name}", "val_loss_other"}
    assert record["val_loss"] == record["val_loss_other"] != record[f"val_loss_{dataset.name}"]
    with pytest.raises(ConfigError, match=rf"select_sources=\['elsewhere'\].*the sources \['{dataset.name}', 'other'\]"):
        _train(tmp_path / "mixed", tmp_path / "bad", "select_sources=[elsewhere]")
    unnamed = rf"source_weights=.*training sources \['{dataset.name}', 'other'\].*unnamed: \['{dataset.name}'\]"
    with pytest.raises(ConfigError, match=unnamed):
        _train(tmp_path / "mixed", tmp_path / "unnamed", "balance=episode", "source_weights={other:1.0}")
    with pytest.raises(ConfigError, match="source_weights=.* needs balance=episode"):
        _train(tmp_path / "mixed", tmp_path / "plain", "balance=none", "source_weights={other:1.0}")
    with pytest.raises(ConfigError, match="must be a mapping of source to weight"):
        _train(tmp_path / "mixed", tmp_path / "list", "balance=episode", "source_weights=[1.0,2.0]")


def test_the_domain_loss_reverses_its_gradient_into_the_features():
    x = torch.tensor([1.0, -2.0, 3.0], requires_grad=True)
    (reverse_gradient(x, 0.25) * torch.tensor([4.0, 8.0, -4.0])).sum().backward()
    assert x.grad.tolist() == [-1.0, -2.0, 1.0]
    torch.manual_seed(0)
    head = torch.nn.Sequential(torch.nn.Linear(3, 1), torch.nn.Flatten(0))
    published = torch.tensor([True, False])
    features = torch.randn(2, 3)
    plain = features.clone().requires_grad_(True)
    torch.nn.functional.binary_cross_entropy_with_logits(head(plain), published.float()).backward()
    head_grad = head[0].weight.grad.clone()
    head.zero_grad()
    reversed_ = features.clone().requires_grad_(True)
    domain_loss(head, reversed_, published, 0.5).backward()
    # the discriminator descends its own loss; the features get the opposite direction, at half the size
    assert torch.allclose(head[0].weight.grad, head_grad)
    assert torch.allclose(reversed_.grad, -0.5 * plain.grad)
    # a batch of one kind has nothing to tell apart
    assert float(domain_loss(head, features, torch.tensor([True, True]), 0.5)) == 0.0


def test_a_domain_adversarial_fine_tune_trains_resumes_and_ships_the_plain_network(trained, dataset, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(dataset, other)
    combine(tmp_path / "mixed", [dataset, other])
    out, _ = trained
    run = (f"pretrained={out / 'best_weights.pt'}", "pretrained_head=true", "lr=3e-3", "max_steps_per_epoch=4")
    plain = load_checkpoint(_train(tmp_path / "mixed", tmp_path / "plain", *run))
    adversarial = load_checkpoint(_train(tmp_path / "mixed", tmp_path / "adv", *run, "domain_weight=1.0", "domain_source=other"))
    weaker = load_checkpoint(_train(tmp_path / "mixed", tmp_path / "weak", *run, "domain_weight=0.1", "domain_source=other"))
    assert adversarial.metadata.training_data["config"]["domain_weight"] == 1.0
    assert set(adversarial.module.state_dict()) == set(plain.module.state_dict())
    # the same draws and discriminator start at both weights: only the reversed gradient's scale tells the networks apart
    weights = [dict(c.module.named_parameters())["features.0.0.weight"] for c in (weaker, adversarial)]
    assert not torch.equal(*weights)
    resume = torch.load(tmp_path / "adv" / "resume.pt", weights_only=False)
    assert set(resume["domain_head"]) == {"0.weight", "0.bias", "2.weight", "2.bias"}
    assert [group["lr"] for group in resume["optimizer"]["param_groups"]][1:] == [1e-3]  # the discriminator at domain_lr
    with pytest.raises(ConfigError, match="saved with a domain discriminator and this run has domain_weight 0"):
        _train(tmp_path / "mixed", tmp_path / "adv", *run, "epochs=2")
    with pytest.raises(ConfigError, match=r"tells 'elsewhere' maps from the others, but the train split of .* has the sources"):
        _train(tmp_path / "mixed", tmp_path / "bad", *run, "domain_weight=1.0", "domain_source=elsewhere")
    with pytest.raises(ConfigError, match="tells 'all' maps from the others.*one of them, with others beside it"):
        _train(dataset, tmp_path / "one", *run, "domain_weight=1.0", "domain_source=all")
    with pytest.raises(ConfigError, match="domain_weight=1.0 needs domain_source"):
        _train(tmp_path / "mixed", tmp_path / "bad", *run, "domain_weight=1.0")
    with pytest.raises(ConfigError, match="domain_weight"):
        _train(tmp_path / "mixed", tmp_path / "bad", *run, "domain_weight=-1.0", "domain_source=other")


def test_refit_sets_a_stricter_operating_point_without_training(trained, dataset, tmp_path, capsys):
    _, checkpoint = trained
    before = load_checkpoint(checkpoint).metadata.metrics["operating_point"]
    out = tmp_path / "strict.pt"
    assert refit_main([str(checkpoint), str(dataset), "--max-val-false-explored", "0", "--out", str(out)]) == 0
    assert "false_explored_rate=0.0000" in capsys.readouterr().out
    meta = load_checkpoint(out).metadata
    point = meta.metrics["operating_point"]
    assert point["max_val_false_explored"] == 0.0 and point["refit_on"] == dataset.name and point["sources"] == ["all"]
    # stricter than training's 1 % bound or the same point (the fp16 weights move the logits a little)
    assert point["logit_margin"] >= before["logit_margin"] - 0.05
    assert meta.metrics["val"]["false_explored_rate"] == 0.0 and set(meta.metrics["val_by_source"]) == {"all"}
    report = evaluate_termination(dataset / "val", out, tmp_path / "eval")
    assert report.metrics["accuracy"] == pytest.approx(meta.metrics["val"]["accuracy"])
    assert report.metrics["false_explored_rate"] == 0.0


def test_refit_with_a_speck_fraction_writes_a_checkpoint_that_reads_every_map_with_it(trained, dataset, tmp_path, capsys):
    _, checkpoint = trained
    out = tmp_path / "specks.pt"
    assert refit_main([str(checkpoint), str(dataset), "--max-val-false-explored", "0.1", "--speck-fraction", "0.001",
                       "--out", str(out)]) == 0
    meta = load_checkpoint(out).metadata
    assert meta.render["speck_fraction"] == 0.001 and load_checkpoint(checkpoint).metadata.render.get("speck_fraction", 0.0) == 0.0
    # the val figures refit stored are those of the maps as the written checkpoint frames them
    report = evaluate_termination(dataset / "val", out, tmp_path / "eval")
    assert report.metrics["accuracy"] == pytest.approx(meta.metrics["val"]["accuracy"])
    assert refit_main([str(checkpoint), str(dataset), "--max-val-false-explored", "0.1", "--speck-fraction", "0.5",
                       "--out", str(tmp_path / "bad.pt")]) == 2
    assert "--speck-fraction" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()


@pytest.mark.parametrize(
    ("args", "match"),
    [(["--max-val-false-explored", "1.5"], "must be in"), (["--max-val-false-explored", "0.1", "--same"], "checkpoint itself")],
)
def test_refit_refuses_a_bad_bound_and_overwriting_its_input(trained, dataset, tmp_path, capsys, args, match):
    _, checkpoint = trained
    out = checkpoint if "--same" in args else tmp_path / "out.pt"
    assert refit_main([str(checkpoint), str(dataset), *[a for a in args if a != "--same"], "--out", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert refit_main([str(checkpoint), str(tmp_path / "nowhere"), "--max-val-false-explored", "0.1", "--out", str(tmp_path / "o.pt")]) == 2
    assert "no manifest.csv" in capsys.readouterr().err
    assert refit_main([str(checkpoint), str(dataset), "--max-val-false-explored", "0.1", "--sources", "published",
                       "--out", str(tmp_path / "o.pt")]) == 2
    assert "holds only ['all']" in capsys.readouterr().err


def test_a_soup_averages_the_trained_heads_and_refuses_models_that_read_their_input_differently(trained, dataset, tmp_path, capsys):
    _, checkpoint = trained
    strict = tmp_path / "strict.pt"
    assert refit_main([str(checkpoint), str(dataset), "--max-val-false-explored", "0", "--out", str(strict)]) == 0
    base = trained_head(load_checkpoint(checkpoint))
    moved = load_checkpoint(strict)
    with torch.no_grad():
        moved.module.features[0][0].weight.add_(0.5)
    other = tmp_path / "moved.pt"
    save_checkpoint(other, moved.module, moved.metadata)
    out = tmp_path / "soup.pt"
    assert soup_main([str(checkpoint), str(other), "--weight", "0.25", "--out", str(out)]) == 0
    assert "no operating point yet" in capsys.readouterr().out
    made = load_checkpoint(out)
    state = made.module.state_dict()
    assert "operating_point" not in made.metadata.metrics
    assert [c["share"] for c in made.metadata.metrics["soup"]["checkpoints"]] == [0.25, 0.75]
    # both inputs' training data travel with the soup, each beside the weights that saw it
    inputs = made.metadata.training_data["soup"]
    assert [(i["weights_sha256"], i["share"]) for i in inputs] == [(load_checkpoint(checkpoint).weights_sha256, 0.25),
                                                                   (load_checkpoint(other).weights_sha256, 0.75)]
    assert inputs[0]["training_data"] == load_checkpoint(checkpoint).metadata.training_data
    assert inputs[1]["training_data"]["splits"]["train"]["images"] > 0
    # the two folded operating points are taken out before averaging: the heads average as trained
    torch.testing.assert_close(state["classifier.1.bias"].float(), base["classifier.1.bias"], atol=2e-3, rtol=0)
    torch.testing.assert_close(state["features.0.0.weight"].float(), base["features.0.0.weight"] + 0.375, atol=2e-3, rtol=0)
    wider = tmp_path / "wider.pt"
    c = load_checkpoint(checkpoint)
    save_checkpoint(wider, c.module, replace(c.metadata, input_size=c.metadata.input_size * 2))
    assert soup_main([str(checkpoint), str(wider), "--out", str(tmp_path / "bad.pt")]) == 2
    assert "differ in input_size" in capsys.readouterr().err
    # a render that leaves out a default (checkpoints from before speck_fraction) reads the input as one that
    # names it; another interpolation does not
    assert c.metadata.render["speck_fraction"] == 0.0
    unnamed = tmp_path / "unnamed.pt"
    save_checkpoint(unnamed, c.module, replace(c.metadata, render={k: v for k, v in c.metadata.render.items() if k != "speck_fraction"}))
    assert soup_main([str(checkpoint), str(unnamed), "--out", str(tmp_path / "unnamed_soup.pt")]) == 0
    nearest = tmp_path / "nearest.pt"
    save_checkpoint(nearest, c.module, replace(c.metadata, render={**c.metadata.render, "interpolation": "nearest"}))
    assert soup_main([str(checkpoint), str(nearest), "--out", str(tmp_path / "bad.pt")]) == 2
    assert "differ in render" in capsys.readouterr().err
    # read at one size and stride, the same two average into a model that says it reads there
    read_there = tmp_path / "read_there.pt"
    size = c.metadata.input_size * 3 // 2
    assert soup_main([str(checkpoint), str(wider), "--input-size", str(size), "--output-stride", "16", "--out", str(read_there)]) == 0
    capsys.readouterr()
    made = load_checkpoint(read_there)
    assert (made.input_size, made.metadata.output_stride, made.cam_grid) == (size, 16, size // 16)
    torch.testing.assert_close(made.module.state_dict()["features.0.0.weight"].float(), base["features.0.0.weight"], atol=2e-3, rtol=0)
    assert soup_main([str(checkpoint), str(wider), "--input-size", str(size), "--output-stride", "8",
                      "--out", str(tmp_path / "bad.pt")]) == 2
    assert "output_stride=8 is not one of" in capsys.readouterr().err
    assert soup_main([str(checkpoint), str(other), "--weight", "1.5", "--out", str(tmp_path / "bad.pt")]) == 2
    assert "must be in [0, 1]" in capsys.readouterr().err


def test_recalibration_sets_batch_norm_statistics_on_train_images_and_can_read_the_model_at_another_size(trained, dataset,
                                                                                                        tmp_path, capsys):
    _, checkpoint = trained
    out = tmp_path / "recal.pt"
    assert recalibrate_main([str(checkpoint), str(dataset), "--images", "6", "--out", str(out)]) == 0
    assert "no operating point yet" in capsys.readouterr().out
    before, after = load_checkpoint(checkpoint), load_checkpoint(out)
    done = after.metadata.metrics["batch_norm_recalibration"]
    assert "operating_point" not in after.metadata.metrics and done["images"] == 6
    # the first BatchNorm's running mean is now the channel mean of the stem convolution over those images
    rows = [r for r in _rows(dataset) if r["split"] == "train"]
    render = before.metadata.render
    images = load_framed_split(dataset, rows, "train", before.input_size, render, 6).images
    with torch.no_grad():
        stem = before.module.features[0][0](preprocess_batch(before, images, torch.device("cpu")))
    torch.testing.assert_close(after.module.features[0][1].running_mean, stem.mean(dim=(0, 2, 3)), atol=2e-3, rtol=2e-3)
    assert not torch.equal(after.module.features[0][1].running_mean, before.module.features[0][1].running_mean)
    moved = [name for name, tensor in before.module.state_dict().items()
             if "running" not in name and "num_batches" not in name and name != "classifier.1.bias"
             and not torch.allclose(tensor.float(), after.module.state_dict()[name].float(), atol=1e-3)]
    assert moved == []
    wider = tmp_path / "wider.pt"
    size = before.input_size * 2
    assert recalibrate_main([str(checkpoint), str(dataset), "--images", "4", "--input-size", str(size), "--output-stride", "16",
                             "--out", str(wider)]) == 0
    read = load_checkpoint(wider)
    assert (read.input_size, read.metadata.output_stride, read.cam_grid) == (size, 16, size // 16)
    assert 0.0 <= read.p_explored(np.full((size, size), 205, dtype=np.uint8)) <= 1.0


@pytest.mark.parametrize(
    ("args", "match"),
    [(["--images", "1"], "at least 2 images"), (["--images", "4", "--sources", "published"], "holds only ['all']"),
     (["--images", "4", "--output-stride", "8"], "not one of"), (["--images", "4", "--same"], "checkpoint itself")],
)
def test_recalibration_refuses_bad_inputs(trained, dataset, tmp_path, capsys, args, match):
    _, checkpoint = trained
    out = checkpoint if "--same" in args else tmp_path / "out.pt"
    assert recalibrate_main([str(checkpoint), str(dataset), *[a for a in args if a != "--same"], "--out", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "out.pt").exists()


def test_readings_measure_a_checkpoint_at_its_own_and_other_sizes(trained, dataset, tmp_path, capsys):
    _, checkpoint = trained
    own = load_checkpoint(checkpoint)
    out = tmp_path / "readings.jsonl"
    args = [str(checkpoint), "--at", f"{own.input_size}:{own.metadata.output_stride}", f"{own.input_size * 2}:16",
            "--manifest", str(dataset / "manifest.csv"), "--real", str(REAL_RUNS), "--out", str(out)]
    assert readings_main(args) == 0
    capsys.readouterr()
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert [(r["input_size"], r["output_stride"], r["cam_grid"]) for r in lines] == [
        (own.input_size, own.metadata.output_stride, own.cam_grid), (own.input_size * 2, 16, own.input_size // 8)]
    # the checkpoint's own reading orders the real runs exactly as training.acceptance does (NaN for both where
    # the small test model gives a run one P throughout)
    expected = {run: round(r["spearman"], 4) for run, r in real_runs(own, REAL_RUNS).items()}
    assert lines[0]["real_runs_spearman"] == pytest.approx(expected, abs=0, nan_ok=True)
    assert set(lines[0]["real_runs_spearman"]) == {"fr79", "intel", "maguayo"}
    for reading in lines:
        assert reading["val"]["false_explored_rate"] <= 0.03 and 0.0 <= reading["val"]["roc_auc"] <= 1.0


@pytest.mark.parametrize(("args", "match"), [(["--at", "384"], "is not SIZE:STRIDE"), (["--at", "64:8"], "not one of"),
                                             (["--at", "64:16", "--real", "nowhere"], "is not a folder")])
def test_readings_refuse_bad_inputs(trained, dataset, capsys, args, match):
    _, checkpoint = trained
    assert readings_main([str(checkpoint), "--manifest", str(dataset / "manifest.csv"), *args]) == 2
    assert match in capsys.readouterr().err
