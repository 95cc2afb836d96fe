# What a node of a lockstep run reports on the wall clock (topic /lockstep/report): whether it
# waits for a late peer and, for each topic it publishes (or, for the recorder, records), how
# many messages so far. Facts about the machine, not about the simulation: never recorded in
# bags, so bags stay a function of the run's inputs.

uint8 STATE_RUNNING = 0            # stepping normally
uint8 STATE_WAITING = 1            # waiting for a peer for longer than stall_warning_s
uint8 STATE_FINISHED = 2           # the run reached its end time; nothing more will be published
uint8 STATE_FAILED = 3             # the node stopped the run (message says why)

builtin_interfaces/Time stamp      # simulated time of the step concerned (the one waited on)
string node                        # reporting node ("plant", "controller", "trajectory", "recorder")
uint8 state                        # one of STATE_*
uint64 step                        # step concerned (simulated time / dt)
string waiting_for                 # the input waited for next (running or waiting): topic and peer node, e.g. "/legs/currents step 1203 (controller)"
string peer                        # the node waited for ("" when none, at the start gate, finished or failed)
float64 waited_s                   # wall time waited so far for that input (s); STATE_WAITING once above stall_warning_s
string[] topics                    # topics published (or, recorder: recorded), same order as counts
uint64[] counts                    # messages published (recorder: written to the bag) on each topic so far
string message                     # what happened, empty when nothing to report
string[] counters                  # named event counts of the node, same order as counter_values (e.g. "deadline_misses", "watchdog_trips", "conflicts"; realtime runs are judged on them)
uint64[] counter_values            # value of each counter so far
