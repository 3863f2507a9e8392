<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS profile every ivrl_ros node loads (ivrl_ros.nodes.dds_profile), unless
     FASTRTPS_DEFAULT_PROFILES_FILE already names another file.

     historyMemoryPolicy DYNAMIC (= DYNAMIC_RESERVE): each sample's payload is allocated when it
     arrives and freed when it leaves the history. rmw_fastrtps's default,
     PREALLOCATED_WITH_REALLOC, keeps every history slot as large as the largest sample it ever
     held: one refused 50 MB weight blob left each agent ~50 MB larger for the rest of its life
     (issue 9, finding 5; measured in test_ros_hardening). The ROS QoS of every topic (reliability,
     durability, depth: ivrl_ros.nodes.qos) are still set in code and honoured: with
     RMW_FASTRTPS_USE_QOS_FROM_XML=1 rmw_fastrtps only leaves what ROS does not set to this file. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="ivrl_ros_reader" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_reader>
    <data_writer profile_name="ivrl_ros_writer" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_writer>
  </profiles>
</dds>
