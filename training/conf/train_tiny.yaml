# A tiny training run for tests: small input, one short epoch, no MLflow.
defaults:
  - train
  - _self_
dataset_dir: ???
output_dir: ???
checkpoint_out: ???
input_size: 64
batch_size: 4
epochs: 1
max_steps_per_epoch: 2
max_val_images: 8
max_test_images: 8
save_every_steps: 2
threads: 1
progress: false
fp16_weights: false
mlflow:
  enabled: false
  tracking_uri: null
  experiment: termination-training
