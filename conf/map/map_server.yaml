# Any ROS map_server map: map=map_server map.path=/path/to/map.yaml [map.start=[x,y,theta]]
# Unknown cells of the map (grey 205 in a map_saver PNG) are outside the world: the robot never enters
# them nor comes closer to them than its radius, a LiDAR beam that reaches one ends there without a
# return (nothing beyond is observed, the cell stays unknown), and they are never part of the reachable
# area that coverage is measured against. So the unexplored edges, ray fans and specks of unknown of a
# real SLAM map are kept out of the run, not treated as free.
# start: null picks the most open cell (farthest from occupied and unknown cells) of the largest region.
# min_reachable_m2: the least free area (m²) reachable from the start; a smaller one is a start-pose error.
source: map_server
path: ???
id: null
start: null
min_reachable_m2: 10.0
