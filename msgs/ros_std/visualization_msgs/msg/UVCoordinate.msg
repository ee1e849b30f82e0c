# Location of the pixel as a ratio of the width of a 2D texture.

float32 u
float32 v
