# What is known of an assistance task phi_k (eq. 2); mirrors packets.TaskNews.
# Times are -1 until they happened.
int32 task_id
geometry_msgs/Point point    # p_k, metres, z = 0
string robot                 # i_k
float64 priority             # rho_k
string status                # discovered | received | confirmed | assigned | active | done | rejected | unservable
float64 duration_s           # T_k
float64 discovered_s
float64 received_s
float64 confirmed_s
float64 done_s
float64 stamp_s              # time of the newest change
string reason
