# std_msgs/msg/Header as ROS 2 Jazzy defines it.
builtin_interfaces/Time stamp
string frame_id
