<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The suite's Fast DDS participant profile: how fast a process finds the others at start-up,
  and how its timed-events thread is scheduled.
  Every process the project starts gets it (stewart_ros.discovery) unless a profile file was
  chosen already (FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE).

  Fast DDS announces a new participant 5 times 100 ms apart, then every 3 s. Node processes
  started together come up over one to two seconds on two cores, so a participant that missed
  another's five announcements found it only at the next 3 s announcement: measured, the
  orchestrator saw two of the four nodes 2.6-3.5 s after they were up, in most runs.
  Announcing 30 times 100 ms apart (3 s) and then every 1 s covers the whole start-up.
  Loopback only: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST still decides where they go.

  The participant's timed-events thread (dds.ev.N) runs under SCHED_BATCH (policy 3 on Linux):
  a reliable writer wakes it on every publish to re-arm its timers, and under the default
  policy the woken thread preempted the publishing node's main thread in the middle of its
  step (two cores). SCHED_BATCH keeps its fair share of the CPU but never preempts on waking.
  Its duties (heartbeats, acknowledgement timing, announcements) are not on the path of a
  delivered sample. Measured (docs/PERFORMANCE.md, seventeenth session): lockstep +26 % beside
  two CPU hogs, +2 to +8 % quiet; nice 19 instead was +18 % quiet but -18 % beside the hogs.

  Discovery timing and that thread are all that is set here; transports and QoS stay
  rmw_fastrtps' own.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="stewart_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>30</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
      <timed_events_thread>
        <scheduling_policy>3</scheduling_policy>
      </timed_events_thread>
    </rtps>
  </participant>
</profiles>
