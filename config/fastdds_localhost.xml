<?xml version="1.0" encoding="UTF-8" ?>
<!-- Faster discovery for the suite's short-lived processes (DESIGN.md section 7): announce a new
     participant 10 times at 50 ms instead of Fast DDS's default pace. Loaded through
     FASTRTPS_DEFAULT_PROFILES_FILE (flop_ros nodes set it to this file unless the user set one). -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="flop_ros_fast_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>10</count>
              <period>
                <nanosec>50000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
