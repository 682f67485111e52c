# The operator's word down a relay chain: the task is `status` (done or
# rejected), with the ring changes and new relay roles that follow;
# mirrors packets.ChainNotice.
int32 task_id
string status
float64 stamp_s
RingChange[] ring_changes
RelayAssignment[] relays
