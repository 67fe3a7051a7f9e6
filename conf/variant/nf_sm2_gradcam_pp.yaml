# @package _global_
# NF+S(-2) with Grad-CAM++ saliency instead of Grad-CAM (the S(f) distribution per provider).
defaults:
  - override /strategy: nf
  - override /saliency: gradcam_pp
beta: -2.0
label: "NF+S(-2) Grad-CAM++"
