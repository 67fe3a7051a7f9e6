# @package _global_
# IG+S(2) with Grad-CAM++ saliency instead of Grad-CAM (the S(f) distribution per provider).
defaults:
  - override /strategy: ig
  - override /saliency: gradcam_pp
beta: 2.0
label: "IG+S(2) Grad-CAM++"
