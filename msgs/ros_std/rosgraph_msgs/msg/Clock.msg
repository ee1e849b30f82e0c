# rosgraph_msgs/msg/Clock as ROS 2 Jazzy defines it: the simulated time published on /clock.
builtin_interfaces/Time clock
