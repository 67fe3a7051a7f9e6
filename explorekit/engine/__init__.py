"""The exploration engine: occupancy grids, maps, LiDAR sensing, frontiers, planning and coverage metrics."""
