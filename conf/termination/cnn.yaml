# The learned termination criterion: explored when P(explored) >= threshold. mode: record (the paper) | stop
cnn:
  name: cnn
  threshold: 0.5
  mode: record
  every_k: 1
  recompute_fraction: ${classifier.recompute_fraction}   # set classifier.recompute_fraction, shared with the saliency providers
  every_s: 100.0   # and read at least every 100 simulated s, so skipping delays T_bar by at most that (null: no bound)
  checkpoint: ${classifier.checkpoint}   # set classifier.checkpoint, shared with the saliency providers
