# One (name, time) pair, e.g. t^i_h: the last time robot `name` reached the operator.
string name
float64 time_s
