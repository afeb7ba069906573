"""MAVLink edge: links, the mission protocol, simulated vehicles.

* :mod:`.link` — ``open_link(connection, ...) -> Link`` (the only user of pymavlink.mavutil),
  ``SigningConfig``, ``discover(link, timeout_s)``.
* :mod:`.mission_client` — ``MissionClient(link, sysid, compid, ...)`` with ``upload``,
  ``download``, ``clear``, ``set_current``, ``upload_verified``; ``verify_mission``;
  ``TransferReport``; raises ``UploadError``.
* :mod:`.sim` — ``SimulatedFleet.start(n)``: MAVSDK MissionRawServer vehicles in child
  processes; ``LossyProxy`` (loopback UDP with loss, duplicates, reordering).
* :mod:`.measure` — parallel-upload and loss-table measurements (``python -m``).
"""
