<?xml version="1.0" encoding="UTF-8" ?>
<!-- Faster discovery for the suite's short-lived processes (DESIGN.md section 7): announce a new
     participant 10 times at 50 ms instead of Fast DDS's default pace, then every 0.5 s instead of
     every 3 s, so that a participant whose first announcements were missed (a busy machine) is found
     within about half a second rather than at the next 3 s announcement (measured under load 7-10:
     worst of 14 trials 0.9 s; with the 3 s period 4 of 11 trials took 3.1-3.4 s). Loaded through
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
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
