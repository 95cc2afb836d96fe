# Status of the controller node (topic /controller/status).

std_msgs/Header header             # stamp: time of the control step
string feedforward_model           # "none", "rigid", "enhanced" or "exact"
bool coupling_compensation         # true when the task-space coupling compensation is active
bool demand_valid                  # false while an invalid demand is being replaced by the last valid one
bool legs_fresh                    # false when LegState is older than the timeout (feedback suspended)
bool[6] saturated                  # legs whose current is at the limit in this step
uint32 saturation_events           # control steps with at least one saturated leg, since start
uint32 rejected_demands            # invalid demands replaced, since start
string message                     # last event, empty when nothing to report
