# Wind measured by the aircraft's wind probe, in the map frame.
std_msgs/Header header
float32 u         # east component, map cells per second
float32 v         # north component, map cells per second
float32 w         # vertical component, metres per second
float32 airspeed  # metres per second
