"""SEDP sample order: the issue-23 discovery defect (a Fast DDS probe that starts with our nodes
never discovers some of a node's endpoints, though every SEDP sample was delivered and acked).

Mechanism (Fast DDS 2.14.5 source): a reader history holds one vector for all writers, ordered by
history_order_cmp (same writer: by sequence number; different writers: by sourceTimestamp) and
filled by sorted_vector_insert (append unless "less than" the last element). A repaired sample
(sn 1, arriving after held later samples) of a writer without INFO_TS (sourceTimestamp 0, what
RustDDS 0.15 sends on SEDP) compares "not less" than another writer's held sample (0 < 0 is false),
is appended after it, and StatefulReader::NotifyChanges (History::get_change_nts stops at the first
sn greater than the wanted one) skips it: that endpoint is never discovered. With a real source
timestamp on every SEDP DATA the vector stays time-ordered and the repaired sample is found.

- test_fastdds_keeps_repaired_sedp_samples_only_when_they_carry_source_timestamps: the mechanism,
  against the real Fast DDS of the Jazzy venv, with two impersonated participants speaking raw RTPS.
- test_node_sedp_samples_carry_source_timestamps: the fix, our node stamps every SEDP DATA (INFO_TS).

Everything runs in the harness's network namespace, on 127.0.0.1 only.
"""

from __future__ import annotations

import os
import select
import socket
import struct
import time
from typing import Dict, List, Optional, Tuple

import pytest

import navros
from navros.hermetic import run_in_netns
import nodekit as nk

pytestmark = pytest.mark.real_rclpy

# ------------------------------------------------------------------------------------------------
# RTPS 2.4 on the wire: the few pieces these tests speak (little endian)

VENDOR_RUSTDDS = b"\x01\x12"
ENTITYID_UNKNOWN = b"\x00\x00\x00\x00"
PARTICIPANT = b"\x00\x00\x01\xc1"
SPDP_WRITER, SPDP_READER = b"\x00\x01\x00\xc2", b"\x00\x01\x00\xc7"
PUB_WRITER, PUB_READER = b"\x00\x00\x03\xc2", b"\x00\x00\x03\xc7"  # SEDP publications
SUB_WRITER, SUB_READER = b"\x00\x00\x04\xc2", b"\x00\x00\x04\xc7"  # SEDP subscriptions
SEDP_READER_OF = {PUB_WRITER: PUB_READER, SUB_WRITER: SUB_READER}

ACKNACK, HEARTBEAT, INFO_TS, INFO_DST, DATA = 0x06, 0x07, 0x09, 0x0E, 0x15

PID_SENTINEL, PID_LEASE, PID_TOPIC_NAME, PID_TYPE_NAME = 0x0001, 0x0002, 0x0005, 0x0007
PID_PROTOCOL_VERSION, PID_VENDORID, PID_RELIABILITY, PID_DURABILITY = 0x0015, 0x0016, 0x001A, 0x001D
PID_UNICAST_LOCATOR, PID_DEFAULT_UNICAST_LOCATOR, PID_METATRAFFIC_UNICAST_LOCATOR = 0x002F, 0x0031, 0x0032
PID_PARTICIPANT_GUID, PID_ENDPOINT_GUID, PID_BUILTIN_ENDPOINT_SET = 0x0050, 0x005A, 0x0058
# participant, publications and subscriptions announcers and detectors
BUILTIN_ENDPOINTS = 0x3F

NTP_FRACTION = 2 ** 32
LOOPBACK = "127.0.0.1"
# participant p of domain 0: metatraffic unicast port 7410 + 2p (the RTPS port mapping)
PARTICIPANT_PORTS = [7410 + 2 * p for p in range(1, 12)]


def new_prefix() -> bytes:
    """A fresh 12-byte GUID prefix of a RustDDS-like participant."""
    return VENDOR_RUSTDDS + os.urandom(10)


def header(prefix: bytes) -> bytes:
    return b"RTPS" + bytes([2, 4]) + VENDOR_RUSTDDS + prefix


def submessage(sid: int, flags: int, body: bytes) -> bytes:
    return struct.pack("<BBH", sid, flags | 0x01, len(body)) + body


def sn_bytes(sn: int) -> bytes:
    return struct.pack("<iI", sn >> 32, sn & 0xFFFFFFFF)


def data(reader: bytes, writer: bytes, sn: int, payload: bytes) -> bytes:
    """DATA with a serialized payload (flags D|E), no inline QoS."""
    return submessage(DATA, 0x04, struct.pack("<HH", 0, 16) + reader + writer + sn_bytes(sn) + payload)


def heartbeat(reader: bytes, writer: bytes, first: int, last: int, count: int) -> bytes:
    return submessage(HEARTBEAT, 0, reader + writer + sn_bytes(first) + sn_bytes(last) + struct.pack("<I", count))


def acknack(reader: bytes, writer: bytes, base: int, num_bits: int, count: int) -> bytes:
    """ACKNACK asking for every sequence number in [base, base + num_bits)."""
    words = [0] * ((num_bits + 31) // 32)
    for i in range(num_bits):
        words[i // 32] |= 1 << (31 - i % 32)
    sn_set = sn_bytes(base) + struct.pack("<I", num_bits) + b"".join(struct.pack("<I", w) for w in words)
    return submessage(ACKNACK, 0, reader + writer + sn_set + struct.pack("<I", count))


def info_ts(t: float) -> bytes:
    sec = int(t)
    return submessage(INFO_TS, 0, struct.pack("<II", sec, int((t - sec) * NTP_FRACTION)))


def info_dst(prefix: bytes) -> bytes:
    return submessage(INFO_DST, 0, prefix)


def param(pid: int, value: bytes) -> bytes:
    value += b"\x00" * (-len(value) % 4)
    return struct.pack("<HH", pid, len(value)) + value


def pl_cdr_le(params: List[bytes]) -> bytes:
    return b"\x00\x03\x00\x00" + b"".join(params) + struct.pack("<HH", PID_SENTINEL, 0)


def locator(port: int) -> bytes:
    return struct.pack("<iI", 1, port) + bytes(12) + socket.inet_aton(LOOPBACK)


def cdr_string(s: str) -> bytes:
    b = s.encode() + b"\x00"
    return struct.pack("<I", len(b)) + b


def spdp_payload(prefix: bytes, port: int) -> bytes:
    return pl_cdr_le([
        param(PID_PROTOCOL_VERSION, bytes([2, 4])),
        param(PID_VENDORID, VENDOR_RUSTDDS),
        param(PID_PARTICIPANT_GUID, prefix + PARTICIPANT),
        param(PID_METATRAFFIC_UNICAST_LOCATOR, locator(port)),
        param(PID_DEFAULT_UNICAST_LOCATOR, locator(port)),
        param(PID_LEASE, struct.pack("<iI", 30, 0)),
        param(PID_BUILTIN_ENDPOINT_SET, struct.pack("<I", BUILTIN_ENDPOINTS)),
    ])


def publication_payload(prefix: bytes, key: int, topic: str, port: int) -> bytes:
    """SEDP DATA(w) of a reliable volatile std_msgs/String writer."""
    return pl_cdr_le([
        param(PID_ENDPOINT_GUID, prefix + struct.pack(">I", key)[1:] + b"\x03"),
        param(PID_PARTICIPANT_GUID, prefix + PARTICIPANT),
        param(PID_TOPIC_NAME, cdr_string(topic)),
        param(PID_TYPE_NAME, cdr_string("std_msgs::msg::dds_::String_")),
        param(PID_RELIABILITY, struct.pack("<IiI", 2, 0, 100_000_000)),  # RELIABLE, max_blocking 0.1 s
        param(PID_DURABILITY, struct.pack("<I", 0)),  # VOLATILE
        param(PID_UNICAST_LOCATOR, locator(port)),
    ])


def parse(datagram: bytes) -> Optional[Tuple[bytes, List[Tuple[int, int, bytes, Optional[float]]]]]:
    """(source guid prefix, [(submessage id, flags, body, source time of the INFO_TS in force)])
    of an RTPS message; None for anything else."""
    if len(datagram) < 20 or datagram[:4] != b"RTPS":
        return None
    prefix, out, i, ts = datagram[8:20], [], 20, None
    while i + 4 <= len(datagram):
        sid, flags = datagram[i], datagram[i + 1]
        (n,) = struct.unpack_from("<H" if flags & 1 else ">H", datagram, i + 2)
        body = datagram[i + 4:] if n == 0 else datagram[i + 4:i + 4 + n]
        if sid == INFO_TS:
            if flags & 0x02:  # invalidate: no timestamp from here on
                ts = None
            else:
                sec, frac = struct.unpack_from("<II" if flags & 1 else ">II", body)
                ts = sec + frac / NTP_FRACTION
        out.append((sid, flags, body, ts))
        if n == 0:
            break
        i += 4 + n
    return prefix, out


def sn_of(body: bytes, at: int, flags: int) -> int:
    hi, lo = struct.unpack_from("<iI" if flags & 1 else ">iI", body, at)
    return (hi << 32) | lo


def parameters(pl: bytes) -> Dict[int, List[bytes]]:
    """The parameter list of a PL_CDR payload (after its 4-byte encapsulation header): pid ->
    values in order (a locator pid may repeat)."""
    little = pl[:2] in (b"\x00\x03", b"\x00\x01")
    out: Dict[int, List[bytes]] = {}
    i = 4
    while i + 4 <= len(pl):
        pid, n = struct.unpack_from("<HH" if little else ">HH", pl, i)
        if pid == PID_SENTINEL:
            break
        out.setdefault(pid & 0x3FFF, []).append(pl[i + 4:i + 4 + n])
        i += 4 + n
    return out


def udpv4_locator(params: Dict[int, List[bytes]], pid: int) -> Optional[Tuple[str, int]]:
    """The first UDPv4 locator (kind 1) of `pid` as (address, port)."""
    for v in params.get(pid, []):
        if len(v) >= 24 and struct.unpack_from("<i", v)[0] == 1:
            return socket.inet_ntoa(v[20:24]), struct.unpack_from("<I", v, 4)[0]
    return None


def data_fields(flags: int, body: bytes):
    """(readerId, writerId, sn, parameters of the serialized payload or {}) of a DATA body."""
    (to_qos,) = struct.unpack_from("<H" if flags & 1 else ">H", body, 2)
    rd, wr, sn = body[4:8], body[8:12], sn_of(body, 12, flags)
    at = 4 + to_qos
    if flags & 0x02:  # inline QoS before the payload
        while at + 4 <= len(body):
            pid, n = struct.unpack_from("<HH" if flags & 1 else ">HH", body, at)
            at += 4 + n
            if pid == PID_SENTINEL:
                break
    return rd, wr, sn, (parameters(body[at:]) if flags & 0x04 else {})


def string_param(v: Optional[bytes]) -> str:
    if not v or len(v) < 4:
        return ""
    (n,) = struct.unpack_from("<I", v)
    return v[4:4 + n].rstrip(b"\x00").decode(errors="replace")


def bind_participant_socket(taken=()) -> Tuple[socket.socket, int]:
    """A UDP socket on 127.0.0.1 at the first free participant port (a remote participant's
    metatraffic and default unicast locator in one)."""
    for port in PARTICIPANT_PORTS:
        if port in taken:
            continue
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind((LOOPBACK, port))
            return s, port
        except OSError:
            s.close()
    raise RuntimeError(f"no free participant port among {PARTICIPANT_PORTS}")


def receive(socks: List[socket.socket], timeout_s: float):
    """[(socket, datagram)] that arrive within timeout_s (all that are queued, at least one if any)."""
    ready, _, _ = select.select(socks, [], [], max(timeout_s, 0.0))
    out = []
    for s in ready:
        while True:
            try:
                out.append((s, s.recv(65536, socket.MSG_DONTWAIT)))
            except BlockingIOError:
                break
    return out


# ------------------------------------------------------------------------------------------------
# 1. the mechanism, against the venv's Fast DDS

class FakeParticipant:
    """A remote participant as raw RTPS: one socket, one SEDP publications writer."""

    def __init__(self, tag: str, taken=()):
        self.tag, self.prefix = tag, new_prefix()
        self.sock, self.port = bind_participant_socket(taken)
        self.hb_count = 0
        self.probe_acked = False  # the probe's publications reader sent us an ACKNACK
        self.acked_through = 0  # the highest sn it acknowledged (its ACKNACK's base - 1)
        self.probe_meta: Optional[Tuple[str, int]] = None  # the metatraffic locator in the probe's SPDP

    def send(self, dest, *subs: bytes) -> None:
        self.sock.sendto(header(self.prefix) + b"".join(subs), dest)

    def topic(self, sn: int) -> str:
        return f"/sedp_order_{self.tag}_{sn}"

    def publication(self, sn: int) -> bytes:
        return data(PUB_READER, PUB_WRITER, sn, publication_payload(self.prefix, sn, "rt" + self.topic(sn), self.port))

    def heartbeat(self, first: int, last: int) -> bytes:
        self.hb_count += 1
        return heartbeat(PUB_READER, PUB_WRITER, first, last, self.hb_count)

    def note(self, datagram: bytes) -> None:
        m = parse(datagram)
        if m is None:
            return
        dst = None
        for sid, flags, body, _ts in m[1]:
            if sid == INFO_DST:
                dst = body[:12]
            elif sid == DATA and body[8:12] == SPDP_WRITER:
                self.probe_meta = udpv4_locator(data_fields(flags, body)[3], PID_METATRAFFIC_UNICAST_LOCATOR) or self.probe_meta
            elif sid == ACKNACK and body[4:8] == PUB_WRITER and dst in (None, self.prefix, bytes(12)):
                self.probe_acked = True
                self.acked_through = max(self.acked_through, sn_of(body, 8, flags) - 1)


def _fastdds_case(stamped: bool) -> dict:
    """A fresh Fast DDS probe, then two impersonated participants A and B whose SEDP samples sn 2..4
    arrive before sn 1 (held with a gap, as after an SPDP that came late), then the repairs A 1,
    B 1, then sn 5 of each (contiguous, so delivered at once: the marker that every earlier sample
    of that writer has had its chance). `stamped`: an INFO_TS before every DATA, in creation order.
    Returns the probe's graph topics."""
    navros.init()
    try:
        node = navros.create_node("sedp_order_probe")
        a = FakeParticipant("a")
        b = FakeParticipant("b", taken=(a.port,))
        fakes = [a, b]
        # the probe, alone in the namespace, is participant 0 (7410); its own SPDP (it announces to
        # the localhost participant ports) says for sure
        probe = (LOOPBACK, 7410)
        deadline = time.monotonic() + 5.0
        next_spdp = 0.0
        while not all(f.probe_acked for f in fakes) and time.monotonic() < deadline:
            told = next((f.probe_meta for f in fakes if f.probe_meta), None)
            if told and told != probe:
                assert told[0] == LOOPBACK, f"the probe announces {told}: not loopback"
                probe, next_spdp = told, 0.0
            if time.monotonic() >= next_spdp:  # (re)announce until the probe's SEDP reader knows us
                for f in fakes:
                    f.send(probe, data(ENTITYID_UNKNOWN, SPDP_WRITER, 1, spdp_payload(f.prefix, f.port)))
                next_spdp = time.monotonic() + 0.5
            for s, d in receive([f.sock for f in fakes], 0.05):
                next(f for f in fakes if f.sock is s).note(d)
        if not all(f.probe_acked for f in fakes):
            raise AssertionError(f"the probe at {probe} never matched the fakes' SEDP writers (no ACKNACK to "
                                 f"0x000003c2 within 5 s): {[(f.tag, f.probe_acked) for f in fakes]}")

        t0 = time.time()

        def stamp(f: FakeParticipant, sn: int) -> List[bytes]:
            # creation order A1 < B1 < A2 < B2 < ...: 1 ms apart
            return [info_ts(t0 + 0.001 * (2 * (sn - 1) + fakes.index(f)))] if stamped else []

        for f in fakes:  # held: sn 2..4 with a gap at 1, the heartbeat announcing 1..4
            for sn in (2, 3, 4):
                f.send(probe, *stamp(f, sn), f.publication(sn))
            f.send(probe, f.heartbeat(1, 4))
        for f in fakes:  # the repairs
            f.send(probe, *stamp(f, 1), f.publication(1))
        for f in fakes:  # the markers
            f.send(probe, *stamp(f, 5), f.publication(5))
            f.send(probe, f.heartbeat(1, 5))

        want = {f.topic(sn) for f in fakes for sn in range(1, 6)}
        markers = {f.topic(5) for f in fakes}
        seen = set()

        def settled() -> bool:
            for s, d in receive([f.sock for f in fakes], 0.0):
                next(f for f in fakes if f.sock is s).note(d)
            seen.update(n for n, _ in node.get_topic_names_and_types() if n.startswith("/sedp_order_"))
            # one receive thread processes the fakes' datagrams in order: once both markers are
            # in the graph, every earlier sample has been delivered or never will be; the
            # ACKNACK answering heartbeat 1..5 says the probe holds (acknowledges) sn 1..5
            return markers <= seen and all(f.acked_through >= 5 for f in fakes)
        complete = navros.spin_until(node, settled, 5.0)
        return dict(seen=sorted(seen), want=sorted(want), settled=complete, probe=probe,
                    acked_through={f.tag: f.acked_through for f in fakes},
                    held=sorted(f.topic(sn) for f in fakes for sn in (2, 3, 4)),
                    repaired=sorted(f.topic(1) for f in fakes))
    finally:
        navros.shutdown()


def test_fastdds_keeps_repaired_sedp_samples_only_when_they_carry_source_timestamps():
    """Guards issue 23's discovery defect. Two participants' SEDP samples held by Fast DDS 2.14's
    publications reader (gap at sn 1), then repaired: without INFO_TS (sourceTimestamp 0, what
    RustDDS 0.15 sent) the repaired sn 1 lands behind the other writer's samples in the shared
    history vector and is never handed to discovery — the endpoint is missing for good, although
    the sample was received; with INFO_TS in creation order every endpoint is discovered."""
    bare = run_in_netns(_fastdds_case, False, timeout_s=30)
    stamped = run_in_netns(_fastdds_case, True, timeout_s=30)

    assert stamped["settled"] and set(stamped["want"]) <= set(stamped["seen"]), \
        f"with INFO_TS the probe still missed {sorted(set(stamped['want']) - set(stamped['seen']))}: {stamped}"

    assert bare["settled"], (f"without INFO_TS the probe did not discover the sn-5 markers or acknowledge sn 1..5 "
                             f"within 5 s: {bare}")
    assert set(bare["held"]) <= set(bare["seen"]), f"without INFO_TS the held samples were not discovered: {bare}"
    lost = sorted(set(bare["repaired"]) - set(bare["seen"]))
    assert lost, (f"without INFO_TS Fast DDS discovered every repaired sample ({bare['seen']}): the history-order "
                  f"defect did not show (a Fast DDS other than 2.14.5's ReaderHistory order?)")
    print(f"without INFO_TS: repaired endpoints never discovered: {lost} (probe acknowledged through sn "
          f"{bare['acked_through']}); with INFO_TS: all {len(stamped['want'])} seen")


# ------------------------------------------------------------------------------------------------
# 2. the fix: our node stamps every SEDP DATA

@nk.reaped
def _node_sedp_case() -> dict:
    """Start the node, be a participant it discovers, ask its SEDP writers for everything and
    record, for every SEDP DATA it sends us, the INFO_TS in force in its datagram."""
    fake_prefix = new_prefix()
    sock, port = bind_participant_socket()
    node_proc = nk.NodeProcess("nav_correction_node", [])
    node_prefix, node_meta = None, None
    deadline = time.monotonic() + 8.0
    while node_meta is None and time.monotonic() < deadline:  # the node's SPDP (it announces to our port)
        for _, d in receive([sock], 0.1):
            m = parse(d)
            for sid, flags, body, _ts in (m[1] if m else []):
                if sid == DATA and body[8:12] == SPDP_WRITER:
                    node_meta = udpv4_locator(data_fields(flags, body)[3], PID_METATRAFFIC_UNICAST_LOCATOR)
                    node_prefix = m[0]
    if node_meta is None:
        raise AssertionError(f"no SPDP from the node on 127.0.0.1:{port} within 8 s:\n{node_proc.output()[-2000:]}")
    assert node_meta[0] == LOOPBACK, node_meta

    def send(*subs: bytes) -> None:
        sock.sendto(header(fake_prefix) + b"".join(subs), node_meta)

    send(data(ENTITYID_UNKNOWN, SPDP_WRITER, 1, spdp_payload(fake_prefix, port)))
    seen: Dict[Tuple[bytes, int], dict] = {}  # (writer, sn) -> first sighting
    unstamped: List[Tuple[str, int, str]] = []  # every DATA occurrence without INFO_TS
    stamps: List[float] = []
    last_hb: Dict[bytes, int] = {}
    acks = 0
    deadline = time.monotonic() + 8.0

    def complete() -> bool:
        return (len(seen) >= 20 and set(last_hb) == {PUB_WRITER, SUB_WRITER}
                and all(all((w, sn) in seen for sn in range(1, last + 1)) for w, last in last_hb.items()))

    while not complete() and time.monotonic() < deadline:
        for _, d in receive([sock], 0.1):
            m = parse(d)
            if m is None or m[0] != node_prefix:
                continue
            for sid, flags, body, ts in m[1]:
                wr = body[4:8] if sid == HEARTBEAT else body[8:12] if sid == DATA else None
                if wr not in SEDP_READER_OF:
                    continue
                if sid == HEARTBEAT:
                    last = sn_of(body, 16, flags)
                    last_hb[wr] = max(last_hb.get(wr, 0), last)
                    if last >= 1:  # ask for everything, whatever we already have
                        acks += 1
                        send(info_dst(node_prefix), acknack(SEDP_READER_OF[wr], wr, 1, min(last, 256), acks))
                    continue
                _, _, sn, params = data_fields(flags, body)
                topic = string_param(params.get(PID_TOPIC_NAME, [None])[0])
                seen.setdefault((wr, sn), dict(topic=topic, ts=ts))
                if ts is None:
                    unstamped.append(("DATA(w)" if wr == PUB_WRITER else "DATA(r)", sn, topic))
                else:
                    stamps.append(ts)
    now = time.time()
    node_proc.stop()
    return dict(n=len(seen), complete=complete(), last_hb={("w" if w == PUB_WRITER else "r"): n for w, n in last_hb.items()},
                topics=sorted({v["topic"] for v in seen.values()}), unstamped=unstamped, stamps=stamps, now=now,
                occurrences=len(unstamped) + len(stamps), log=node_proc.output()[-2000:])


def test_node_sedp_samples_carry_source_timestamps():
    """Guards issue 23's fix: the node (our vendored RustDDS) puts an INFO_TS with the current time
    before every SEDP DATA(w)/DATA(r) it sends, so Fast DDS orders its repaired SEDP samples
    correctly (see the test above). Without it a Fast DDS peer starting with the node may never
    discover some of the node's endpoints."""
    r = run_in_netns(_node_sedp_case, timeout_s=40)
    assert r["n"] >= 20 and "rt/nav/corrected" in r["topics"], \
        f"the node sent only {r['n']} SEDP DATA (want ≥ 20, rt/nav/corrected among them): {r['topics']}\n{r['log']}"
    assert not r["unstamped"], (f"{len(r['unstamped'])} of {r['occurrences']} SEDP DATA the node sent carry no INFO_TS "
                                f"(sourceTimestamp 0 on Fast DDS: the issue-23 discovery defect), e.g. "
                                f"{r['unstamped'][:5]}")
    off = [t for t in r["stamps"] if abs(t - r["now"]) > 60.0]
    assert not off, f"SEDP INFO_TS more than 60 s from now ({r['now']:.3f}): {off[:5]}"
    assert len(set(r["stamps"])) > 1, f"every SEDP INFO_TS is the same time {r['stamps'][:1]}: not the sample's own"
    print(f"node: {r['n']} SEDP DATA (heartbeat last {r['last_hb']}), {r['occurrences']} sent, all with INFO_TS, "
          f"{len(set(r['stamps']))} distinct times")


# ------------------------------------------------------------------------------------------------
# 3. the node's disposals: a Fast DDS peer forgets its endpoints when it exits

@nk.reaped
def _exit_case() -> dict:
    node_proc = nk.NodeProcess("nav_correction_node", [])
    navros.init()
    try:
        node = navros.create_node("exit_probe")
        raw = node._node if hasattr(node, "_node") else node

        def ours():
            return sorted(t for t, _ in raw.get_topic_names_and_types() if t.startswith("/nav/"))
        up = navros.spin_until(node, lambda: "nav_correction_node" in raw.get_node_names() and len(ours()) >= 4, 15.0)
        before = ours()
        t0 = time.monotonic()
        node_proc.stop()
        gone = navros.spin_until(node, lambda: not ours(), 10.0)
        return dict(up=up, before=before, gone=gone, after_s=time.monotonic() - t0, left=ours(), log=node_proc.output()[-2000:])
    finally:
        navros.shutdown()


def test_a_fast_dds_peer_forgets_the_nodes_endpoints_as_soon_as_it_exits():
    """Issue 23 (regression): RustDDS disposed its endpoints and participant with the key only as a
    serialized parameter list (28 bytes), which Fast DDS 2.14 ignores ("Ignoring Serialized Payload
    for too large key-only data"): after the node exited, a Fast DDS peer listed its topics for
    50 s, until the participant's lease ran out. The vendored RustDDS adds PID_KEY_HASH to every
    dispose; the peer drops them at once (0.02 s measured)."""
    r = run_in_netns(_exit_case, timeout_s=60)
    assert r["up"], f"the probe never saw the node and its /nav topics: {r['before']}\n{r['log']}"
    assert r["gone"], f"{r['after_s']:.1f} s after the node exited a Fast DDS peer still lists {r['left']}"
    print(f"node exited: a Fast DDS peer dropped {r['before']} in {r['after_s']:.3f} s")
