# @package _global_
# Table I configuration NF: strategy nf, beta = 0.
defaults:
  - override /strategy: nf
beta: 0.0
label: "NF"
