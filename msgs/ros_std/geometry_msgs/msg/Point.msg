# geometry_msgs/msg/Point as ROS 2 Jazzy defines it.
float64 x
float64 y
float64 z
