# What crosses the limited radio (interface.Packet).  Exactly one body is set:
# one element of `data`, `agreement`, `ping` or `notice`, or `kind` + `blob` for
# other bodies (kind names the body: a flykites_msgs type whose serialised bytes
# are in blob, or "json" for a UTF-8 JSON document).  kind "" with no element = no body.
std_msgs/Header header
string src
string dst                           # "" = every agent in range
float64 sent_s
DataExchange[] data
MeetingAgreement[] agreement
string kind
uint8[] blob
ChainPing[] ping                     # 0 or 1 element
ChainNotice[] notice                 # 0 or 1 element
