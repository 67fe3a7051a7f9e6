# The run ends when no reachable frontier is left (always active).
frontiers_exhausted:
  name: frontiers_exhausted
  mode: stop
