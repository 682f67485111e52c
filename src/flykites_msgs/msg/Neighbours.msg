# The agents the radio of one agent currently hears (Def. 1), sorted by name.
std_msgs/Header header
string[] names
