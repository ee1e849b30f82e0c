# Used to send raw mesh files.

string filename
uint8[] data
