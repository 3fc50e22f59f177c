<?xml version="1.0" encoding="UTF-8"?>
<!-- The umis graph's Fast DDS participant profile: a participant that has not announced
     itself for 8 s is taken for gone (Fast DDS's default is 20 s). Announcements come from
     Fast DDS's own threads every 0.5 s, whatever the Python code of the node is doing, so a
     node that is busy (planning a long goal) or starved of CPU stays alive: 16 announcements
     must be missed in a row (3 s, 6 of them, was once missed by every board of a graph on a
     machine loaded far beyond its two cores). A killed process leaves the graph within 8 s of
     wall time; in lockstep sim time waits meanwhile, so what the graph does after a death is
     the same. Everything else stays at the middleware's defaults. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="umis_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>8</sec></leaseDuration>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
