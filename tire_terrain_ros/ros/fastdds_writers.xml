<?xml version="1.0" encoding="UTF-8" ?>
<!-- The node's Fast DDS writers (tire_terrain_ros.ros.dds): ROS QoS still sets reliability,
     history, depth and durability; this profile sets only what ROS QoS cannot. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="tire_terrain_writers" is_default_profile="true">
      <times>
        <!-- NACKs for a sample are ignored for 5 ms after it is sent: at the default 0 the
             writer's event thread wakes after every sample, 4000 times a second at 4 wheels x 1 kHz -->
        <nackSupressionDuration><sec>0</sec><nanosec>5000000</nanosec></nackSupressionDuration>
      </times>
    </data_writer>
  </profiles>
</dds>
