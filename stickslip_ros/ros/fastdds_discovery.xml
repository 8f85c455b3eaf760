<?xml version="1.0" encoding="UTF-8" ?>
<!-- stickslip_ros's participants announce themselves every 0.1 s (Fast DDS: 3 s), so that a node
     started beside them learns them within a fraction of a second (stickslip_ros/ros/discovery.py).
     Used only when no other Fast DDS profile is chosen; the rest stays Fast DDS's default. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="stickslip_ros_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>100000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
