# Status of the trajectory node (topic /trajectory/status).

uint8 STATE_WAITING = 0            # waiting for /clock or subscribers
uint8 STATE_RUNNING = 1            # streaming demands
uint8 STATE_DONE = 2               # profile finished; the last demand is being held
uint8 STATE_REFUSED = 3            # profile failed its workspace/limit check and is not streamed

std_msgs/Header header             # stamp: simulated time of the status
string profile                     # profile name, e.g. "heave_300mm", "roll_13deg", "sine", "waypoints"
uint8 state                        # one of STATE_*
float64 elapsed_s                  # profile time elapsed (s)
float64 duration_s                 # total profile duration (s)
string message                     # reason for REFUSED, or other event
