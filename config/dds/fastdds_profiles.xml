<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS profile every ivrl_ros node loads (ivrl_ros.nodes.dds_profile), unless
     FASTRTPS_DEFAULT_PROFILES_FILE already names another file.

     Readers of /trainer/weights (the only topic with large samples) use history memory DYNAMIC
     (= DYNAMIC_RESERVE): a sample's payload is allocated when it arrives and freed when it leaves
     the history. Under rmw_fastrtps's default, PREALLOCATED_WITH_REALLOC, every history slot keeps
     the size of the largest sample it ever held: one refused 50 MB weight blob left each agent
     ~50 MB larger for the rest of its life (issue 9, finding 5; test_ros_hardening test_5). Every
     other endpoint keeps that default: DYNAMIC everywhere cost the learning team ~1/3 of its
     lockstep steps/s (bench/ros_latency.py). rmw_fastrtps picks a profile by topic name; with
     RMW_FASTRTPS_USE_QOS_FROM_XML=1 it leaves what ROS does not set (the memory policy) to this
     file, and the ROS QoS set in code (reliability, durability, depth: ivrl_ros.nodes.qos) are
     still honoured. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="ivrl_ros_reader" is_default_profile="true">
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
    <data_writer profile_name="ivrl_ros_writer" is_default_profile="true">
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="/trainer/weights">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_reader>
    <!-- the same for the ONNX export of the weights (agent_node backend:=onnx) -->
    <data_reader profile_name="/trainer/policy_onnx">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
