# Ablation: random blobs with Grad-CAM's value statistics, no relation to the map. statistics: match_gradcam | relu_field
name: random
checkpoint: null
theta: 0.1
threshold: 0.5
every_k: 1
image_size: null
statistics: match_gradcam
blob_cells: null
