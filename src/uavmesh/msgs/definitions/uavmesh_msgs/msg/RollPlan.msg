# A trajectory segment uplinked by the ground planner: H roll commands, one per time step.
std_msgs/Header header   # stamp: GPS time at which roll[0] starts
uint32 round_id          # planning round that produced this plan
float32 dt               # seconds each roll command is held
float32[10] roll         # roll angles, radians
