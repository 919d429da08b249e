<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS 2.9 profile for the Discovery Server process itself, so that it
  uses the same transport as the nodes (UDPv4 only, no shared memory):

    fast-discovery-server -i 0 -l 10.0.0.1 -p 11811 -x dds/profiles/discovery_server.xml
    (or: fastdds discovery -i 0 -l 10.0.0.1 -p 11811 -x ...)

  Without -x the server also opens shared-memory segments in /dev/shm, which
  a server killed by a signal leaves behind (and which, in a container,
  need `ipc: host` to be of any use). -i, -l and -p given on the command
  line override the prefix and the listening locator written below (the
  tool's rule: command-line arguments win over the XML).

  The nodes do not load this file: they become clients of the server with
  `--discovery-server HOST:PORT` (or CAS_DISCOVERY_SERVER) on top of their
  own profile (udp_only.xml across hosts; loopback.xml for a server on
  127.0.0.1). See docs/deployment.md.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cas_ds_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cas_discovery_server" is_default_profile="true">
      <rtps>
        <name>cas_discovery_server</name>
        <!-- Server id 0 (the prefix `fastdds discovery -i 0` uses); -i N
             replaces it with 44.53.<N>.5f.45.50.52.4f.53.49.4d.41. -->
        <prefix>44.53.00.5f.45.50.52.4f.53.49.4d.41</prefix>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>cas_ds_udp</transport_id>
        </userTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SERVER</discoveryProtocol>
            <!-- As the nodes' profiles: a vanished client is dropped after
                 3 s, not the default 20 s. -->
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <!-- Default listening locator: every interface, port 11811 (the
               port clients assume when --discovery-server omits it). -->
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>0.0.0.0</address>
                <port>11811</port>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
