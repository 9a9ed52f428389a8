"""The parameter client of the Cyclone interop peer: rcl_interfaces over plain Cyclone DDS in
rmw_cyclonedds_cpp's request/reply mapping (a 16-byte header — client id, sequence — in front of
each request and reply; topics `rq/<node>/<service>Request`, `rr/<node>/<service>Reply`). The
same calls as navros.params.ParameterClient (which is rclpy's, i.e. Fast DDS's mapping)."""

from __future__ import annotations

import random
import time

from ..params import SERVICES, ParameterClient, ParameterServiceError
from . import facade
from .msgs import get_message, get_service


class CycloneParameterClient(ParameterClient):
    message = staticmethod(get_message)

    def _make_impl(self, node, target):
        return _CycloneImpl(node, target)


class _CycloneImpl:
    """rcl_interfaces over Cyclone DDS in rmw_cyclonedds_cpp's request/reply mapping."""

    def __init__(self, node, target: str):
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        self.node = node
        part = node.context.participant
        q = facade.qos(10)
        # like rmw_cyclonedds's publication instance handle: a random 64-bit id per client
        self.guid = random.getrandbits(63) | 1
        self.seq = 0
        self.ends = {}
        for s, t in SERVICES.items():
            Req, Resp = get_service(f"rcl_interfaces/srv/{t}")
            w = DataWriter(part, Topic(part, f"rq{target}/{s}Request", Req), qos=q)
            r = DataReader(part, Topic(part, f"rr{target}/{s}Reply", Resp), qos=q)
            self.ends[s] = (Req, w, r)

    def wait(self, timeout_sec: float) -> bool:
        def ready():
            return all(len(w.get_matched_subscriptions()) > 0 and len(r.get_matched_publications()) > 0
                       for _, w, r in self.ends.values())
        from . import spin_until
        return spin_until(self.node, ready, timeout_sec)

    def close(self) -> None:
        self.ends = {}

    def call(self, service: str, fields: dict, timeout_sec: float):
        Req, w, r = self.ends[service]
        self.seq += 1
        seq = self.seq
        w.write(Req(navros_request_guid=self.guid, navros_request_seq=seq, **fields))
        got = []

        def answered():
            for s in r.take(N=64):
                if getattr(s, "navros_request_guid", None) == self.guid and s.navros_request_seq == seq:
                    got.append(s)
            return bool(got)
        deadline = time.monotonic() + timeout_sec
        while not answered():
            if time.monotonic() > deadline:
                raise ParameterServiceError(
                    f"{service}: no reply within {timeout_sec} s (the server must speak rmw_cyclonedds_cpp's "
                    f"request/reply mapping, as nav_correction_node does)")
            self.node._spin_once(0.005)
        return got[0]
