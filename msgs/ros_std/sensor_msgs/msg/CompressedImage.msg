# This message contains a compressed image.

std_msgs/Header header
string format
uint8[] data
