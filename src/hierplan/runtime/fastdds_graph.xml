<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile of the graph's node processes (hierplan.runtime.graph):
     each participant declares a 5 s lease and announces itself every second, so a process
     that dies without saying goodbye (kill -9) is forgotten with its endpoints within about
     5 s (Fast DDS's default lease: 20 s); and readers and writers allocate each sample's
     payload as it comes and free it when it leaves the history (DYNAMIC), so one huge message
     does not keep its size reserved in every history slot for the life of the process
     (rmw_fastrtps's default, PREALLOCATED_WITH_REALLOC). Loaded with
     RMW_FASTRTPS_USE_QOS_FROM_XML=1; the ROS QoS set in code still apply. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="hierplan_graph_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>5</sec></leaseDuration>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_reader profile_name="hierplan_graph_reader" is_default_profile="true">
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
  </data_reader>
  <data_writer profile_name="hierplan_graph_writer" is_default_profile="true">
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
  </data_writer>
</profiles>
