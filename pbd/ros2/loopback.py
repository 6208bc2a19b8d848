"""DDS settings that keep ROS 2 traffic on this machine (tests, examples, benchmarks).

Both middlewares of a mixed test are confined to the loopback interface:

- **Cyclone DDS** (pbd's side): the loopback interface only, multicast off,
  discovery by unicast to 127.0.0.1 (:func:`cyclone_config`).
- **Fast DDS** (rclpy's side, ``rmw_fastrtps_cpp``): a profiles file whose
  participant uses a UDPv4 transport only (no shared memory, no builtin
  transports), unicast locators and initial peers on 127.0.0.1, no multicast
  locator (:func:`fastdds_profiles`); set through both
  ``FASTRTPS_DEFAULT_PROFILES_FILE`` and ``FASTDDS_DEFAULT_PROFILES_FILE``
  (older and newer Fast DDS read one each).
- ROS 2's own switch ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
  domain id of the caller's (a random one per test: tests never meet).

:func:`loopback_env` writes the files into a directory and returns the
environment a process (pbd's or rclpy's) needs.
"""

from __future__ import annotations

import random
from pathlib import Path

MAX_PARTICIPANTS = 32
"""Participants per domain that unicast discovery finds on this machine."""
ROS_DOMAIN_IDS = range(1, 102)
"""Domain ids whose DDS ports are valid on every platform (ROS 2's safe range)."""

_COMPATIBILITY = """<Compatibility>
      <!-- Fast DDS 3 announces XTypes type information Cyclone would reject (eProsima = 1.15) -->
      <IgnoreTypeInformation>1.15</IgnoreTypeInformation>
    </Compatibility>"""


def cyclone_compatibility() -> str:
    """Cyclone settings every pbd node needs to talk to rclpy on Fast DDS."""
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
        f"{_COMPATIBILITY}</Domain></CycloneDDS>"
    )


def cyclone_config() -> str:
    """Cyclone DDS on the loopback interface only, no multicast, unicast discovery."""
    return f"""<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1" multicast="false"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <DontRoute>true</DontRoute>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>{MAX_PARTICIPANTS}</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    {_COMPATIBILITY}
  </Domain>
</CycloneDDS>
"""


def fastdds_profiles() -> str:
    """A Fast DDS default participant profile with localhost-only locators."""
    lo = "<locator><udpv4><address>127.0.0.1</address></udpv4></locator>"
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>pbd_loopback_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>{MAX_PARTICIPANTS}</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="pbd_loopback" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>pbd_loopback_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <defaultUnicastLocatorList>{lo}</defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>{lo}</metatrafficUnicastLocatorList>
          <initialPeersList>{lo}</initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def random_domain_id(rng: random.Random | None = None) -> int:
    return (rng or random.SystemRandom()).choice(ROS_DOMAIN_IDS)


def loopback_env(directory: Path, domain_id: int) -> dict[str, str]:
    """Write the Cyclone and Fast DDS files into ``directory``; the environment to use."""
    directory.mkdir(parents=True, exist_ok=True)
    cyclone = directory / "cyclonedds.xml"
    fastdds = directory / "fastdds_profiles.xml"
    cyclone.write_text(cyclone_config(), encoding="utf-8")
    fastdds.write_text(fastdds_profiles(), encoding="utf-8")
    return {
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "CYCLONEDDS_URI": cyclone.as_uri(),
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(fastdds),
        "FASTDDS_DEFAULT_PROFILES_FILE": str(fastdds),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
