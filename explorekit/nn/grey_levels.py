"""The grey levels of a map image, as ROS ``map_saver`` writes them and the published data set uses."""

UNKNOWN_GREY = 205
FREE_GREY = 254
OCCUPIED_GREY = 0
