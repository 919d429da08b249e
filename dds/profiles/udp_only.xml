<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS 2.9 profiles for nodes in separate containers on a docker bridge
  network (or separate hosts): UDPv4 only, no shared memory (containers do not
  share /dev/shm unless `ipc: host`), default multicast discovery (a bridge
  network carries multicast between its containers). Not restricted to the
  loopback: do not use it for tests on a machine whose external interface
  must stay quiet; loopback.xml is for that.

  Select it with Participant::Options::profiles_file, or export
  FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/dds/profiles/udp_only.xml.
  Profile names are the same as in loopback.xml, so code does not change:
    participant  cas_participant
    data_writer / data_reader  cas_latched, cas_step, cas_presence
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cas_udp</transport_id>
        <type>UDPv4</type>
        <!-- Per-step maps may exceed 64 KB: larger socket buffers avoid drops
             of fragment bursts (the kernel caps them at net.core.*mem_max). -->
        <sendBufferSize>1048576</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cas_participant" is_default_profile="true">
      <rtps>
        <name>cas_node</name>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>cas_udp</transport_id>
        </userTransports>
        <builtin>
          <discovery_config>
            <!-- As loopback.xml: a vanished container is dropped after 3 s. -->
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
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
      </topic>
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time><sec>1</sec></max_blocking_time>
        </reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <liveliness>
          <kind>AUTOMATIC</kind>
          <lease_duration><sec>1</sec></lease_duration>
          <announcement_period><nanosec>250000000</nanosec></announcement_period>
        </liveliness>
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
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <liveliness>
          <kind>AUTOMATIC</kind>
          <lease_duration><sec>1</sec></lease_duration>
        </liveliness>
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
      </topic>
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time><sec>1</sec></max_blocking_time>
        </reliability>
        <durability><kind>VOLATILE</kind></durability>
        <liveliness>
          <kind>AUTOMATIC</kind>
          <lease_duration><sec>1</sec></lease_duration>
          <announcement_period><nanosec>250000000</nanosec></announcement_period>
        </liveliness>
      </qos>
      <times>
        <heartbeatPeriod><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="cas_step">
      <topic>
        <historyQos><kind>KEEP_ALL</kind></historyQos>
      </topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>VOLATILE</kind></durability>
        <liveliness>
          <kind>AUTOMATIC</kind>
          <lease_duration><sec>1</sec></lease_duration>
        </liveliness>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
