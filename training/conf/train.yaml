# Fine-tuning: python -m training.train [key=value ...]
# The shipped checkpoint: see training/MODEL_CARD.md for the exact command.
dataset_dir: datasets/termination
output_dir: training_runs/b1         # the run's folder: resume state, best weights, figures
checkpoint_out: ${output_dir}/termination_b1.pt
overwrite: false           # an existing checkpoint_out outside output_dir (or a shipped model, explorekit/data) is replaced only with true
input_size: 256            # 500 as in the paper; smaller for CPU
encoding: frontier         # grey (the grey value in all 3 channels) | frontier (grey, frontier mask, occupied mask) | long_frontier (frontier runs of ≥ 1/32 of the side only; explorekit.nn.input_encoding)
downscale: levels          # map image → input: levels (walls kept black, snapped to the three grey levels) | walls (area, walls kept black) | area (plain averaging)
margin_fraction: 0.1       # framing: crop to the known pixels plus this share of their box's longer side (explorekit.nn.render.frame_map_image)
speck_fraction: 0.0        # unknown pockets of at most this share of the framed square drawn free before the model reads a map (explorekit.nn.specks); ≤ 0.001
output_stride: 16          # 16: B1 without its last downsampling, a 16 × 16 CAM at 256 px | 32: the plain B1
batch_size: 16
epochs: 10
max_steps_per_epoch: null  # null: one pass over the training images per epoch
max_train_images: null     # null: all
max_val_images: null
max_test_images: null
lr: 1.0e-4                 # Adam
weight_decay: 0.0
max_val_false_explored: 0.01  # operating point: the lowest P(explored) threshold with at most this share of val not-explored maps called explored, folded into the head (training.operating_point); null keeps 0.5
patience: 3                # early stopping on validation loss
select_sources: null        # val sources (training.combine's folder names) whose loss picks the best model and stops early; null: every val map
balance: class_weights     # class_weights (loss weights) | episode (each episode shows both labels equally often, training.sampling) | none
batch_norm: train          # train: BatchNorm statistics follow the batches | frozen: kept as loaded (pretrained=), for fine-tuning at small batches
frozen_stages: 0           # the first N of B1's 9 feature stages (1: the stem) keep their weights and BatchNorm statistics as loaded (pretrained=), so a fine-tune changes only the later stages and the head; at most 8, so the CAM's stage learns
late_weight: 0.0           # balance=episode: tilt an episode's not-explored draws towards its last snapshots, weight exp(late_weight * coverage)
source_weights: null       # balance=episode: {source: weight} share of the batches per source (training.combine's folder names), every training source named; null: every episode equally likely
saliency_weight: 0.0       # > 0: add saliency_weight · (1 − Pearson) between our not-explored CAM and the manifest's reference heat (training.distill)
saliency_shape_weight: 0.0 # > 0: add saliency_shape_weight · the mean squared difference of the two heats min-max normalised, as the θ threshold sees them (training.distill)
missing_heat_max_fraction: null  # a share: a simulated not-explored snapshot that misses at most this much of its final free cells takes its missing map as reference heat (training.missing_maps); null: none
teacher: null              # a weights file (as for pretrained=) whose readings the fine-tune keeps: teacher_weight · KL(teacher ‖ student) (training.teacher)
teacher_weight: 0.0        # > 0 with teacher=
teacher_sources: null      # the training sources the teacher reads, e.g. [published]; null: every training map
domain_weight: 0.0         # > 0: a discriminator tells domain_source maps from the others by the pooled features, its gradient reversed into the network at this scale (training.domain)
domain_source: null        # the source of one kind of map, e.g. published
domain_lr: 1.0e-3          # the discriminator's Adam learning rate: it starts fresh, so it learns faster than the network it reads
zoom_probability: 0.5      # share of training images shrunk onto an unknown canvas (training.data.augment)
zoom_range: [0.5, 1.0]     # their scale factor
zoom_thin_walls: 0.0       # share of them averaged without keeping every wall pixel: thin, broken walls as in the published images
artefact_probability: 0.0  # share of training images given the specks and free rays of real SLAM maps (training.artefacts)
artefact_rays: single      # single: lone rays in random directions | fans: fans of rays aimed away from the known map, as through windows | mixed: one of the two per image
pretrained: null           # a local EfficientNet-B1 state dict; never downloaded
pretrained_head: false     # keep the pretrained file's 2-class head (continuing an earlier stage) instead of a fresh one
device: auto               # auto: CUDA when present
amp: auto                  # auto: bf16 autocast on CUDA, off on CPU | off | bf16
max_minutes: null          # wall-clock budget of this process's training; the epoch in progress ends early
threads: 2
load_workers: 2            # threads decoding the data set's PNGs
seed: 0
save_every_steps: 100      # resume state cadence
fp16_weights: true         # store the checkpoint weights as fp16 (~13 MB)
progress: true
mlflow:
  enabled: true
  tracking_uri: null       # null: sqlite:///<cwd>/mlflow.db (absolute)
  experiment: termination-training
