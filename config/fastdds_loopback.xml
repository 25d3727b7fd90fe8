<?xml version="1.0" encoding="UTF-8" ?>
<!-- The graph's DDS transport: UDP on 127.0.0.1 only, no shared memory.
     Selected by config/graph.yaml (dds_profile) for every node launch_graph starts, and by
     scripts/env.sh for the shell's own tools. Why (docs/real_time.md, "Transport"): under
     SCHED_FIFO the shared-memory transport held a participant's send lock for 200-350 ms
     while a new participant was being discovered, and rclpy's publish waits for that lock
     holding the interpreter lock, so the whole process stopped.
     The explicit unicast locators matter: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
     rmw_fastrtps adds an unspecified metatraffic locator, which Fast DDS 2.14 fills with
     shared-memory locators even when only UDP is configured; given 127.0.0.1 it does not. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="loopback_udp" is_default_profile="true">
      <rtps>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
        </builtin>
        <userTransports>
          <transport_id>udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
