<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS 2.9 profiles for running every node on one machine with all DDS
  traffic on the loopback: UDPv4 bound to 127.0.0.1 for discovery and data,
  unicast discovery to 127.0.0.1 (or a Discovery Server on 127.0.0.1, which
  scripts/run_local.sh starts). Nothing leaves through an external interface
  (dds/check_loopback.sh proves it for the ping-pong, the self test and a
  paper run).

  No shared-memory transport, on purpose. With it, a process that stops
  reading (SIGSTOP, a crash, a long pause) fills its port; the writers' sends
  to it fail and Fast DDS 2.9 hands them to its asynchronous flow-controller
  thread, and when that reader then goes away, the writer and the flow
  controller take their locks in opposite orders and the writing process
  deadlocks (eProsima/Fast-DDS#5432, fixed after 2.9). Measured here: the
  pause test stalled in 2 runs of 4 with shared memory, in 0 of 15 without.
  UDP on loopback costs the same per step for this system's messages, never
  blocks a sender, and leaves nothing in /dev/shm after a kill -9.

  Loaded by cas_dds::Participant (explicitly, by path); plain Fast DDS
  programs read it when FASTRTPS_DEFAULT_PROFILES_FILE names it.

  Profile names used by code (cas_dds/participant.hpp):
    participant  cas_participant
    data_writer / data_reader  cas_latched, cas_step, cas_presence
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cas_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- Bind and send only on 127.0.0.1: no socket on eth0 at all. -->
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- Unicast discovery reaches the participants whose id is below
             this range (each process takes the next free id per domain), and
             two participants both above it never meet. The default (4) is
             too small for 1 base station + 1 channel emulator + N robots. -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <!-- A step's burst of maps (fragments of samples above 64 KB on a
             large grid) must fit the receiver's socket buffer; the kernel
             caps these at net.core.rmem_max / wmem_max. -->
        <sendBufferSize>1048576</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cas_participant" is_default_profile="true">
      <rtps>
        <name>cas_node</name>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>cas_udp_loopback</transport_id>
        </userTransports>
        <builtin>
          <discovery_config>
            <!-- Peers are declared lost by the Hello's own liveliness (1 s,
                 cas_presence below) and the nodes' grace time, not by this
                 lease: it only frees the discovery state of a vanished
                 participant, so it may be long. Few lease checks and few
                 announcements keep the background traffic of a large team
                 low (each participant announces itself to every participant
                 id in maxInitialPeersRange), and make the lease-check race
                 at shutdown that Fast DDS 2.9 asserts on (PDP.cpp:1140) rare. -->
            <leaseDuration>
              <sec>10</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>2</sec>
            </leaseAnnouncement>
          </discovery_config>
          <!-- Announce to 127.0.0.1 (ports of participant ids 0..range-1,
               range raised by cas_dds to the team size + 8) instead
               of the default multicast group 239.255.0.1. -->
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>

    <!-- Latched state: reliable, transient local, last value per instance.
         Late joiners receive it on matching (channel survey). -->
    <data_writer profile_name="cas_latched">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>1</depth>
        </historyQos>
        <!-- No resource limit may refuse a sample: Fast DDS's defaults
             (10 instances, 400 samples per instance, 5000 samples) silently
             cap the team size (keyed topics hold one instance per robot).
             0 = unlimited. -->
        <resourceLimitsQos>
          <max_samples>0</max_samples>
          <max_instances>0</max_instances>
          <max_samples_per_instance>0</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time><sec>1</sec></max_blocking_time>
        </reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <!-- Lost samples are repaired after a heartbeat; the 3 s default would
           stall a step for seconds. -->
      <times>
        <heartbeatPeriod><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
      <!-- Unbounded sequences: payloads grow as needed. -->
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="cas_latched">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>1</depth>
        </historyQos>
        <!-- No resource limit may refuse a sample: Fast DDS's defaults
             (10 instances, 400 samples per instance, 5000 samples) silently
             cap the team size (keyed topics hold one instance per robot).
             0 = unlimited. -->
        <resourceLimitsQos>
          <max_samples>0</max_samples>
          <max_instances>0</max_instances>
          <max_samples_per_instance>0</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>

    <!-- Presence (Hello): latched like cas_latched, but with per-writer
         MANUAL_BY_TOPIC liveliness that cas_dds::Presence asserts every
         250 ms. AUTOMATIC liveliness in Fast DDS 2.9 is shared between all
         writers of the remote participants (eProsima/Fast-DDS#4373), so a
         killed process would only be noticed after the participant lease. -->
    <data_writer profile_name="cas_presence">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>1</depth>
        </historyQos>
        <!-- No resource limit may refuse a sample: Fast DDS's defaults
             (10 instances, 400 samples per instance, 5000 samples) silently
             cap the team size (keyed topics hold one instance per robot).
             0 = unlimited. -->
        <resourceLimitsQos>
          <max_samples>0</max_samples>
          <max_instances>0</max_instances>
          <max_samples_per_instance>0</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time><sec>1</sec></max_blocking_time>
        </reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>1</sec></lease_duration>
        </liveliness>
      </qos>
      <times>
        <heartbeatPeriod><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="cas_presence">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>1</depth>
        </historyQos>
        <!-- No resource limit may refuse a sample: Fast DDS's defaults
             (10 instances, 400 samples per instance, 5000 samples) silently
             cap the team size (keyed topics hold one instance per robot).
             0 = unlimited. -->
        <resourceLimitsQos>
          <max_samples>0</max_samples>
          <max_instances>0</max_instances>
          <max_samples_per_instance>0</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <liveliness>
          <kind>MANUAL_BY_TOPIC</kind>
          <lease_duration><sec>1</sec></lease_duration>
        </liveliness>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>

    <!-- Per-step traffic: reliable, keep all, volatile. Writers must wait for
         their readers to match before the first step (volatile: a reader
         that matches later does not get older samples). -->
    <data_writer profile_name="cas_step">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <!-- No resource limit may refuse a sample: Fast DDS's defaults
             (10 instances, 400 samples per instance, 5000 samples) silently
             cap the team size (keyed topics hold one instance per robot).
             0 = unlimited. -->
        <resourceLimitsQos>
          <max_samples>0</max_samples>
          <max_instances>0</max_instances>
          <max_samples_per_instance>0</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time><sec>1</sec></max_blocking_time>
        </reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
      <times>
        <heartbeatPeriod><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="cas_step">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
        <!-- No resource limit may refuse a sample: Fast DDS's defaults
             (10 instances, 400 samples per instance, 5000 samples) silently
             cap the team size (keyed topics hold one instance per robot).
             0 = unlimited. -->
        <resourceLimitsQos>
          <max_samples>0</max_samples>
          <max_instances>0</max_instances>
          <max_samples_per_instance>0</max_samples_per_instance>
        </resourceLimitsQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
