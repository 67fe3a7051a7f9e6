# IG*: exact information gain on the ground-truth map, a perfect map predictor (alpha = 0.5).
name: ig_star
alpha: 0.5
ig_beams: 360
