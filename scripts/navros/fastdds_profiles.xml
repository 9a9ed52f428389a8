<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults of the navros rclpy backend (FASTRTPS_DEFAULT_PROFILES_FILE, unless the user
     set one). Why: a sample lost on loopback under load is repaired only when the writer's next
     heartbeat makes the reader ask for it; Fast DDS's default heartbeat period is 3 s, and reliable
     in-order delivery holds every later sample back meanwhile — GNSS arriving past the node's 1 s
     fusion horizon, gaps in the corrected stream at the end of a flight. 50 ms bounds that. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="navros_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
