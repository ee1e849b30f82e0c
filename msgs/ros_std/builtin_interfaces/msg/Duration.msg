# Duration defines a period between two time points.

int32 sec
uint32 nanosec
