# generate_tiny with one small procedural building in its test split: the held-out set of the test of
# training/gpu_run.sh PUBLISHED= (HELDOUT=generate_tiny_heldout), which generates the test split alone.
defaults:
  - generate_tiny
  - _self_
splits:
  test:
    procedural: 1
