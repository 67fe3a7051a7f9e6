# Grad-CAM++ of the not-explored class, as pytorch-grad-cam computes it. impl: auto | fast | pytorch_grad_cam
name: gradcam_pp
checkpoint: ${classifier.checkpoint}   # set classifier.checkpoint, shared with the cnn criterion
theta: 0.1
threshold: 0.5
every_k: 1
recompute_fraction: ${classifier.recompute_fraction}   # set classifier.recompute_fraction, shared with the cnn criterion
image_size: null
target_layer: features.-1
impl: auto
torchscript: true   # forward-only CAM through a frozen TorchScript copy (BatchNorm folded, fused); false: eager
