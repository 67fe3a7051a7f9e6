# Bundled KTH floor plan 50052750 (652x856 cells at 0.1 m).
# start: the default start pose [x, y, theta] (m, rad), in free space clear of walls.
source: bundled
id: kth_50052750
start: [31.45, 7.65, 0.0]
# min_reachable_m2: the least free area (m²) reachable from the start; a smaller one is a start-pose error.
min_reachable_m2: 10.0
