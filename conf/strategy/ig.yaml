# IG: optimistic information gain, unknown space assumed free (alpha = 0.5).
name: ig
alpha: 0.5
ig_beams: 360
