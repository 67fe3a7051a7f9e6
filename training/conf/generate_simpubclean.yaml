# Clean-LiDAR runs of generate_simpub.yaml's worlds (stage 38c, training/MODEL_CARD.md), as
# generate_simwideclean.yaml is to generate_simwide.yaml: the simulator's own LiDAR and a perfect map.
defaults:
  - generate_simpub
  - _self_
dataset_dir: datasets/simpubclean
splits:
  train:
    published_runs: 0
    published_clean_runs: 1
