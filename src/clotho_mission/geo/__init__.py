"""Geodesy: a local East-North-Up frame at a WGS84 origin (:class:`.frame.EnuFrame`).

It knows nothing of scenarios: its origin is anything with ``lat_deg``, ``lon_deg``, ``alt_m``.
"""
