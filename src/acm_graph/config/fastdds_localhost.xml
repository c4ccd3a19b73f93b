<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the ACM graph on one machine: UDP on the loopback
  interface only (no socket on the machine's external addresses). env.sh makes
  it the default (FASTRTPS_DEFAULT_PROFILES_FILE) unless ACM_DDS_LOCALHOST=0;
  for a graph over several machines see docs/setup.md ("Network and security").

  No shared-memory transport (issue 29). Fast DDS's shared memory hands a sample
  to a reader process through a port guarded by a mutex in the shared segment: a
  reader stopped (SIGSTOP, a debugger, a starved process) while its listener
  holds that mutex blocks every writer that sends to it until it runs again. In
  the graph, mount_sim's synchronous publish to a stopped controller waited the
  whole stop, and with it the graph: 4 of 225 stops of 0.3 s caught mount_sim's
  main thread in boost::interprocess_mutex::lock under SharedMemManager::
  Port::try_push (py-spy, a controller stopped and continued once a second over
  a 60 s run). Its listener health check also held every partner of a killed
  process for about a second. Over UDP a stopped or killed reader holds nobody:
  the kernel drops what its full socket buffer cannot take, and the reliable
  protocol resends. The sockets get 4 MiB buffers (the kernel's rmem_max and
  wmem_max bound what it grants) for the large samples of a 20 kHz block.

  Memory given back (issue 29). rmw_fastrtps gives every reader and writer the
  history memory policy PREALLOCATED_WITH_REALLOC: a payload buffer grows to the
  largest sample it ever held and keeps that size until the endpoint is
  destroyed. One /acm/harmonic with 5 M elements in each array (280 MB
  serialized), refused by the controller as it should be, left the controller at
  351 MB RSS for good (83 MB before): one 273 MB anonymous mapping, the reader's
  reallocated payload; Python and glibc had given theirs back when the callback
  returned. With DYNAMIC (DYNAMIC_RESERVE: a payload is allocated for its sample
  and freed when the sample is taken) the controller was back at 84 MB within
  0.1 s of the refusal (/acm/coil_sense, 4 x 5 M: 237 MB kept, 84 MB with
  DYNAMIC); DYNAMIC_REUSABLE kept the 273 MB like the rmw's default.
  test/integration/test_controller_hardening.py checks both.

  The rmw takes the memory policy from this file only with
  RMW_FASTRTPS_USE_QOS_FROM_XML=1 (env.sh sets it with this file); it then also
  leaves the publication mode, data sharing and the discovery endpoints' memory
  policy to the file, so the default profiles below restate what the rmw (Jazzy)
  sets itself: synchronous publication, PREALLOCATED_WITH_REALLOC, data sharing
  off. The QoS of qos.py (reliability, history, depth, durability) is applied on
  top as before. Only the readers of the topics whose messages a node refuses by
  size (acm_graph.msg_arrays.MAX_ARRAY) and that a node may be sent from outside
  its graph get DYNAMIC: a profile named after the topic applies to every reader
  of that topic (a small sample costs one allocation more).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>acm_loopback_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="acm_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>acm_loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <!-- (as the rmw sets: discovery messages larger than 5000 bytes) -->
        <readerHistoryMemoryPolicy>PREALLOCATED_WITH_REALLOC</readerHistoryMemoryPolicy>
        <writerHistoryMemoryPolicy>PREALLOCATED_WITH_REALLOC</writerHistoryMemoryPolicy>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="acm_writer" is_default_profile="true">
    <qos>
      <publishMode>
        <kind>SYNCHRONOUS</kind>
      </publishMode>
      <data_sharing>
        <kind>OFF</kind>
      </data_sharing>
    </qos>
    <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
  </data_writer>
  <data_reader profile_name="acm_reader" is_default_profile="true">
    <qos>
      <data_sharing>
        <kind>OFF</kind>
      </data_sharing>
    </qos>
    <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
  </data_reader>
  <!-- The controller's inputs: a refused oversized sample gives its memory back. -->
  <data_reader profile_name="/acm/harmonic">
    <qos>
      <data_sharing>
        <kind>OFF</kind>
      </data_sharing>
    </qos>
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
  </data_reader>
  <data_reader profile_name="/acm/coil_sense">
    <qos>
      <data_sharing>
        <kind>OFF</kind>
      </data_sharing>
    </qos>
    <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
  </data_reader>
</profiles>
