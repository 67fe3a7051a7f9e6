# Any ROS map_server map: map=map_server map.path=/path/to/map.yaml [map.start=[x,y,theta]]
source: map_server
path: ???
id: null
start: null
