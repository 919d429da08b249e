<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS 2.9 profile for a Discovery Server that serves the nodes of one
  machine (scripts/run_local.sh starts one per run with it):

    fast-discovery-server -i 0 -l 127.0.0.1 -p PORT -x dds/profiles/discovery_server_loopback.xml

  UDPv4 bound to 127.0.0.1 only (no shared memory, no socket on another
  interface), so the server never sends anything off the loopback. The nodes
  join it with `--discovery-server 127.0.0.1:PORT` on top of loopback.xml.
  Why a server on one machine: with the profiles' unicast discovery every
  participant exchanges its endpoints with every other one (traffic grows
  with the square of the team, and at 64 robots discovery does not converge
  here); with a server each node learns only of the peers it shares a topic
  with. See README, "Discovery".
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cas_ds_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- A team's start-up is a burst of announcements to the server. -->
        <sendBufferSize>1048576</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cas_discovery_server_loopback" is_default_profile="true">
      <rtps>
        <name>cas_discovery_server</name>
        <!-- Server id 0; `-i N` on the command line replaces it. -->
        <prefix>44.53.00.5f.45.50.52.4f.53.49.4d.41</prefix>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>cas_ds_loopback</transport_id>
        </userTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SERVER</discoveryProtocol>
            <!-- The nodes' lease (loopback.xml): 10 s. -->
            <leaseDuration>
              <sec>10</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>2</sec>
            </leaseAnnouncement>
            <!-- How often the server processes and relays what it learnt:
                 the 450 ms default would add up to that to every start-up
                 (the nodes use 50 ms too, cas_dds::Participant). -->
            <clientAnnouncementPeriod>
              <nanosec>50000000</nanosec>
            </clientAnnouncementPeriod>
          </discovery_config>
          <!-- -l and -p on the command line replace this locator. -->
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
                <port>11811</port>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
