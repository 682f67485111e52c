# Heartbeat from the task robot along its relay chain to the operator: the
# operator counts T_k only while pings arrive (Def. 2); mirrors packets.ChainPing.
int32 task_id
float64 origin_s             # when the task robot sent it [s]
float64 linked_since_s       # latest start of an unbroken link run along the links crossed [s]; -inf: not said
