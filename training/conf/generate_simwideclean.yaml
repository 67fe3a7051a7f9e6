# Clean-LiDAR runs of generate_simwide.yaml's buildings (stage 37, training/MODEL_CARD.md), as
# generate_simclean.yaml is to generate_sim9c.yaml: the simulator's own LiDAR and a perfect map.
defaults:
  - generate_simwide
  - _self_
dataset_dir: datasets/simwideclean
splits:
  train:
    procedural_runs: 0
    procedural_clean_runs: 1
