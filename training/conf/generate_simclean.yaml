# Clean-LiDAR snapshots beside sim9c (stage 24, training/MODEL_CARD.md): generate_sim9c.yaml's buildings, each
# explored once more with the simulator's own LiDAR and a perfect map (the sensor of `explorekit run` and of
# the held-out KTH set's fourth run), instead of the noisy LiDAR with SLAM error.
defaults:
  - generate_sim9c
  - _self_
dataset_dir: datasets/simclean
splits:
  train:
    procedural_runs: 0
    procedural_clean_runs: 1
    kth_runs: 0
    kth_clean_runs: 1
    kth_tile_runs: 0
    kth_tile_clean_runs: 1
  val:
    procedural_runs: 0
    procedural_clean_runs: 1
    kth_runs: 0
    kth_clean_runs: 1
