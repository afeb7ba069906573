"""Geodesy: the scenario's local East-North-Up frame (:class:`clotho_mission.geo.frame.EnuFrame`)."""
