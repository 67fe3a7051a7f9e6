# Grad-CAM of the termination classifier's not-explored class (the paper). impl: auto | fast | pytorch_grad_cam
name: gradcam
checkpoint: null
theta: 0.1
threshold: 0.5
every_k: 1
image_size: null
target_layer: features.-1
impl: auto
