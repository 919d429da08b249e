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
            <!-- As loopback.xml: the Hello liveliness finds lost peers; this
                 lease only frees a vanished container's discovery state. -->
            <leaseDuration>
              <sec>10</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>2</sec>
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
