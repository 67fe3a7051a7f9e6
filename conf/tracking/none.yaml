# No tracking: results are only written to the run folder.
backend: none
