# Published worlds beside sim9c (stage 38, training/MODEL_CARD.md): the free space of the last map of each of
# the 182 train-split environments of the published manifest, walled in (training/published_worlds.py), its
# longer side drawn in 40-100 m (the held-out KTH buildings: 78-86 m); one noisy-LiDAR run with SLAM error
# each, as in generate_sim9c.yaml. No procedural or KTH plan, and no val or test split.
defaults:
  - generate_sim9c
  - _self_
dataset_dir: datasets/simpub
splits:
  train:
    procedural: 0
    kth: []
    kth_runs: 0
    kth_tile_runs: 0
    procedural_sets: []
    published_worlds: {manifest: datasets/published/manifest.csv, count: 182, longer_side_m: [40.0, 100.0]}
    published_runs: 1
  val:
    procedural: 0
    kth: []
    kth_runs: 0
    procedural_sets: []
