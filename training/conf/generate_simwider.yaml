# Still more buildings (stage 37, training/MODEL_CARD.md): generate_simwide.yaml's recipe on 240 procedural plans
# and 120 long ones after its seeds, one noisy-LiDAR run with SLAM error each.
defaults:
  - generate_simwide
  - _self_
dataset_dir: datasets/simwider
splits:
  train:
    procedural: 240
    seed_start: 160
    procedural_sets:
      - {name: long, count: 120, seed_start: 80, options: {min_side_m: 14.0, max_side_m: 80.0, window_probability: 0.05}}
