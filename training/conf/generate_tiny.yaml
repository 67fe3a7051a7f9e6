# A tiny data set for tests: two small buildings, short intervals, small images.
defaults:
  - generate
  - _self_
dataset_dir: ???
n_jobs: 1
progress: false
interval_s: 60.0
image_size: 64
rotated_fraction: 0.0
strategies: [nf]
realism:                  # no SLAM error and no clutter: the tiny data set of the tests
  slam_sigma_xy_m: [0.0, 0.0]
  slam_sigma_theta_deg: [0.0, 0.0]
  clutter_per_100m2: [0.0, 0.0]
procedural:
  min_side_m: 20.0
  max_side_m: 22.0
  window_probability: 0.15
splits:
  train:
    procedural: 0
    procedural_runs: 1
    seed_start: 0
    kth: [kth_50052751]
    kth_runs: 1
    kth_tile_runs: 0
    procedural_clean_runs: 0
    kth_clean_runs: 0
    kth_tile_clean_runs: 0
    procedural_sets: []
  val:
    procedural: 1
    procedural_runs: 1
    seed_start: 0
    kth: []
    kth_runs: 1
    kth_tile_runs: 0
    procedural_clean_runs: 0
    kth_clean_runs: 0
    kth_tile_clean_runs: 0
    procedural_sets: []
  test:
    procedural: 0
    procedural_runs: 1
    seed_start: 0
    kth: []
    kth_runs: 1
    kth_tile_runs: 0
    procedural_clean_runs: 0
    kth_clean_runs: 0
    kth_tile_clean_runs: 0
    procedural_sets: []
