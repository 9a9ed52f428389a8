"""Loopback pinning for Cyclone DDS: what keeps every harness run on this host.

Why: these machines must send nothing off-host, and Cyclone by default uses the first multicast
capable interface. Before any Cyclone participant exists we set CYCLONEDDS_URI (unless the user set
it) to an inline XML config that pins Cyclone to `lo`, turns multicast off, lists 127.0.0.1 as the
only peer and uses ParticipantIndex auto (unicast discovery then needs an index per participant;
MaxAutoParticipantIndex allows many peers on one host; SPDPInterval 1 s so late joiners are found fast).

Widening: set ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (the ROS 2 Jazzy variable) and we leave Cyclone's
defaults alone; or set CYCLONEDDS_URI yourself. ROS_LOCALHOST_ONLY=1 / range LOCALHOST keep the pin.
"""

import os

MAX_AUTO_PARTICIPANT_INDEX = 60

LOOPBACK_XML = (
    "<CycloneDDS><Domain Id=\"any\">"
    "<General>"
    "<Interfaces><NetworkInterface name=\"lo\" multicast=\"false\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast>"
    "</General>"
    "<Discovery>"
    "<ParticipantIndex>auto</ParticipantIndex>"
    f"<MaxAutoParticipantIndex>{MAX_AUTO_PARTICIPANT_INDEX}</MaxAutoParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers>"
    # Re-announce every second: a peer that starts later and does not unicast its own SPDP to
    # our port is found within 1 s instead of Cyclone's default 30 s.
    "<SPDPInterval>1s</SPDPInterval>"
    "</Discovery>"
    "</Domain></CycloneDDS>"
)


def discovery_widened(env=None) -> bool:
    env = os.environ if env is None else env
    return env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper() == "SUBNET"


def ensure_loopback_env(env=None) -> str:
    """Set CYCLONEDDS_URI to the loopback config unless the user chose otherwise.

    Returns a short description of what is in force (for logs). Call before creating a Cyclone
    participant; Cyclone reads the variable when the first participant of a domain is made.
    """
    env = os.environ if env is None else env
    if env.get("CYCLONEDDS_URI"):
        return "CYCLONEDDS_URI set by the user"
    if discovery_widened(env):
        return "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET: Cyclone defaults (network-wide discovery)"
    env["CYCLONEDDS_URI"] = LOOPBACK_XML
    return "loopback only (lo, no multicast, peer 127.0.0.1)"


def domain_id(explicit=None, env=None) -> int:
    env = os.environ if env is None else env
    if explicit is not None:
        return int(explicit)
    v = env.get("ROS_DOMAIN_ID", "").strip()
    return int(v) if v else 0
