# @package _global_
# NF+S(-2) with the random saliency baseline instead of Grad-CAM (the S(f) distribution per provider).
defaults:
  - override /strategy: nf
  - override /saliency: random
beta: -2.0
label: "NF+S(-2) random"
