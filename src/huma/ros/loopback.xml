<?xml version="1.0" encoding="UTF-8"?>
<!-- huma's default Cyclone DDS configuration: loopback only, unicast discovery, no multicast.
     - interface lo: every packet is sent from 127.0.0.1, so none leaves the machine;
     - no multicast: no multicast socket, no multicast discovery;
     - ExtendedPacketInfo true: Cyclone drops discovery (SPDP) packets that arrive over any other
       interface, and a system without IP_PKTINFO fails at startup instead of accepting them.
     Cyclone DDS 11 still binds its two unicast receive sockets (ports 7410 + 250 * domain + 2 * index
     and the next one) to 0.0.0.0: no configuration option binds them to 127.0.0.1 (docs/guarantees.md).
     ROS 2 peers on this machine need ROS_LOCALHOST_ONLY=1 (Humble) or an equivalent profile.
     Use it for other tools too: CYCLONEDDS_URI=file://<this file> cyclonedds ls -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <ExtendedPacketInfo>true</ExtendedPacketInfo>
    </Internal>
  </Domain>
</CycloneDDS>
