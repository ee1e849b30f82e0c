# builtin_interfaces/msg/Time as ROS 2 Jazzy defines it: seconds and nanoseconds of a time point.
int32 sec
uint32 nanosec
