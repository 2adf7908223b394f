<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the processes `mars-lander graph` starts (ros/graph.py isolated_env sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless the caller has set it).
  Reliable writers send a heartbeat every 50 ms instead of Fast DDS's default 3 s, so the
  dynamics node's final wait_for_all_acked (its last states, phase events and observations
  acknowledged by the recorder and the GNC) ends within ~0.1 s instead of 1.5-2.8 s
  (scripts/bench_graph.py, docs/graph.md "Throughput"). Nothing else is changed: discovery,
  transports and QoS stay rmw_fastrtps' defaults.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="mars_lander_graph_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
