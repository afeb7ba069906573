"""The lossy loopback UDP proxy used by the loss tests (it lives in clotho_mission.mavlink.sim so
that benchmarks outside the tests can use it too)."""

from clotho_mission.mavlink.sim import LossyProxy, ProxyStats

__all__ = ["LossyProxy", "ProxyStats"]
