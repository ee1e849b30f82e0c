# This represents an orientation in free space in quaternion form.
# (Jazzy gives w the default 1; this copy has no defaults: set w = 1 for the identity.)

float64 x
float64 y
float64 z
float64 w
