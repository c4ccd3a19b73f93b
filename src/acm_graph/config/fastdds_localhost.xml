<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile of the ACM graph on one machine: UDP on the
  loopback interface only (no socket on the machine's external addresses) and
  shared memory between the local processes. env.sh makes it the default
  (FASTRTPS_DEFAULT_PROFILES_FILE) unless ACM_DDS_LOCALHOST=0; for a graph over
  several machines see docs/setup.md ("Network and security").
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>acm_loopback_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>acm_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="acm_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>acm_loopback_udp</transport_id>
        <transport_id>acm_shm</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
