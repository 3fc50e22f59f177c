<?xml version="1.0" encoding="UTF-8"?>
<!-- bench/bench_dds_floor.py --transports: the package's profile (umis_msgs_py/data/
     fastdds_liveness.xml: 8 s lease, 0.5 s announcements) with Fast DDS's UDPv4 transport
     only, no shared memory: what the graph would pay to leave /dev/shm alone. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="umis_participant_udp" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_only</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>8</sec></leaseDuration>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
