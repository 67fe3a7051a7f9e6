# More buildings beside sim9c (stage 36, training/MODEL_CARD.md): 120 procedural plans and 60 long ones that
# no other set draws (seeds after generate_sim9c.yaml's train seeds), one noisy-LiDAR run with SLAM error each,
# as in generate_sim9c.yaml; no KTH plan (sim9c holds the four train plans) and no val or test split.
defaults:
  - generate_sim9c
  - _self_
dataset_dir: datasets/simwide
splits:
  train:
    procedural: 120
    seed_start: 40
    kth: []
    kth_runs: 0
    kth_tile_runs: 0
    procedural_sets:
      - {name: long, count: 60, seed_start: 20, options: {min_side_m: 14.0, max_side_m: 80.0, window_probability: 0.05}}
  val:
    procedural: 0
    kth: []
    kth_runs: 0
    procedural_sets: []
