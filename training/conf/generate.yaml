# Dataset generation: python -m training.generate [key=value ...]
# The shipped data set: this file as it is (see training/MODEL_CARD.md), with realism.slam_* and
# realism.clutter_per_100m2 at [0.0, 0.0] (it was generated before they existed).
dataset_dir: datasets/termination
n_jobs: 2
progress: true
interval_s: 25.0          # simulated seconds between snapshots
image_size: 500           # rendered snapshot side (px), the published convention
margin_m: 10.0            # render crop margin around the known cells
interpolation: area       # area keeps thin walls when the crop is larger than the image
image_format: render      # render: the known cells framed (margin_m, interpolation); published: the whole map in the published format
missing_maps: false       # also write what each not-explored snapshot misses, in its image's frame (missing/, training/missing_maps.py)
robot_radius_m: 0.2
max_time_s: 6000.0        # safety limit of simulated time per episode (a truncated run is labelled against its own end)
min_final_coverage: 0.85  # episodes that end with less of their reachable area known are left out
max_outside_fraction: 0.05  # procedural buildings the robot can leave are left out
rotated_fraction: 0.5     # procedural buildings turned by a random angle
strategies: [nf, ig, ig_star]
labels:                   # the published rule (training/labels.py), applied on each run's reachable area
  max_missing_fraction: 0.02
  scale: 0.15
  eps: 10.0
  min_samples: 10
  min_cluster_points: 60
  downscale: any         # any | linear (the published code's bilinear read; training/labels.py)
realism:                  # per-episode sensor noise, drawn uniformly (beams: one of)
  noise_sigma_m: [0.005, 0.08]
  dropout: [0.0, 0.15]
  beams: [180, 360, 720]
  range_m: [6.0, 12.0]
  slam_sigma_xy_m: [0.0, 0.03]      # per-episode scan registration error (simulator.slam); [0, 0]: a perfect map
  slam_sigma_theta_deg: [0.0, 0.3]
  clutter_per_100m2: [0.0, 12.0]    # furniture of each procedural building (map.clutter_per_100m2), drawn per building
procedural:               # options of the procedural map source (conf/map/procedural.yaml)
  min_side_m: 20.0
  max_side_m: 45.0
  window_probability: 0.15
kth_tiles:                # windows of a split's own KTH plans, about the size of the held-out buildings
  size_cells: 800
  stride_cells: 700
splits:
  train:
    procedural: 110
    procedural_runs: 1
    seed_start: 0
    kth: [kth_50010535_PLAN1, kth_50010535_PLAN2, kth_50015847, kth_50015848]
    kth_runs: 1
    kth_tile_runs: 2
    procedural_clean_runs: 1   # further runs with the simulator's own LiDAR, the sensor of `explorekit run`
    kth_clean_runs: 2
    kth_tile_clean_runs: 2
    procedural_sets:       # long, narrow and large floors: the held-out KTH buildings are up to 1:3
      - {name: long, count: 50, seed_start: 0, options: {min_side_m: 14.0, max_side_m: 80.0, window_probability: 0.05}}
  val:
    procedural: 16
    procedural_runs: 1
    seed_start: 0
    kth: [kth_50037764_PLAN1]
    kth_runs: 2
    kth_tile_runs: 1
    kth_clean_runs: 1
    kth_tile_clean_runs: 1
    procedural_sets:
      - {name: long, count: 8, seed_start: 0, options: {min_side_m: 14.0, max_side_m: 80.0, window_probability: 0.05}}
  test:
    procedural: 0
    procedural_runs: 1
    seed_start: 0
    kth: [kth_50052751, kth_50052752, kth_50052754, kth_50052748, kth_50052750]
    kth_runs: 3
    kth_tile_runs: 0
    kth_clean_runs: 1
