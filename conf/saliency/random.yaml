# Ablation: random blobs with Grad-CAM's value statistics, no relation to the map. statistics: match_gradcam | relu_field
name: random
checkpoint: ${classifier.checkpoint}   # set classifier.checkpoint, shared with the cnn criterion
theta: 0.1
threshold: 0.5
every_k: 1
recompute_fraction: ${classifier.recompute_fraction}   # set classifier.recompute_fraction, shared with the cnn criterion
image_size: null
statistics: match_gradcam
blob_cells: null
