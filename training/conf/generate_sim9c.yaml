# The simulated snapshots of stages 9c-17 (training/MODEL_CARD.md, Data): generate.yaml with 40 procedural
# plans, 20 long ones and the four train KTH plans whole and as tiles; val 6 + 3 procedural plans and
# kth_50037764_PLAN1; no test split (the held-out KTH snapshots are generated on their own).
defaults:
  - generate
  - _self_
dataset_dir: datasets/sim9c
interval_s: 50.0
splits:
  train:
    procedural: 40
    procedural_clean_runs: 0
    kth_clean_runs: 0
    kth_tile_clean_runs: 0
    kth_tile_runs: 1
    procedural_sets:
      - {name: long, count: 20, seed_start: 0, options: {min_side_m: 14.0, max_side_m: 80.0, window_probability: 0.05}}
  val:
    procedural: 6
    kth_runs: 1
    kth_tile_runs: 0
    kth_clean_runs: 0
    kth_tile_clean_runs: 0
    procedural_sets:
      - {name: long, count: 3, seed_start: 0, options: {min_side_m: 14.0, max_side_m: 80.0, window_probability: 0.05}}
  test:
    kth: []
    kth_clean_runs: 0
