"""How an autopilot flies a mission: pure models (ArduPlane's L1 release leg) for the release, the safety check and tests."""
