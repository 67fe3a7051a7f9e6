# @package _global_
# IG+S(2) with the random saliency baseline instead of Grad-CAM (the S(f) distribution per provider).
defaults:
  - override /strategy: ig
  - override /saliency: random
beta: 2.0
label: "IG+S(2) random"
