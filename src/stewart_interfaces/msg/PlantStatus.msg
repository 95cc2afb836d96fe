# Status of the plant simulator node (topic /plant/status).

uint8 MODE_RUNNING = 0             # integrating the commanded currents
uint8 MODE_WAITING = 1             # started, no command received yet (lockstep waits here)
uint8 MODE_SAFE_STATE = 2          # watchdog or rejected input: currents forced to the safe action
uint8 MODE_END_STOP = 3            # running, at least one leg is on a stroke end stop
uint8 MODE_FINISHED = 4           # lockstep: the run reached its end time (end_time_s); no more steps

std_msgs/Header header             # stamp: simulated time of the status
uint8 mode                         # one of MODE_*
string mode_name                   # human-readable mode ("running", "waiting", "safe_state", "end_stop", "finished")
string timing_mode                 # "realtime" or "lockstep"
uint64 step                        # plant steps integrated so far
float64 sim_time_s                 # simulated time since start (s)
float64 achieved_rate_hz           # realtime: achieved step rate over the last status period (Hz, wall clock); lockstep: 0 (wall-clock facts go to /lockstep/report)
float64 jitter_p99_s               # 99th percentile of |step period - nominal| over the last status period (s; realtime mode, 0 in lockstep)
uint32 rejected_commands           # commands rejected so far (non-finite, out of range, wrong size)
uint32 watchdog_trips              # times the watchdog entered the safe state
bool[6] on_end_stop                # true where leg i is beyond a stroke limit
string message                     # last event, empty when nothing to report
