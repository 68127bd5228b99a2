<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile of the graph's node processes (hierplan.runtime.graph):
     each participant declares a 5 s lease and announces itself every second, so a process
     that dies without saying goodbye (kill -9) is forgotten with its endpoints within about
     5 s (Fast DDS's default lease: 20 s). -->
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
</profiles>
