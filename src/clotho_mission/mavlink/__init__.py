"""MAVLink edge: links, the mission protocol, parameters and home, simulated vehicles.

* :mod:`.link` — ``open_link(connection, ...) -> Link`` (the only user of pymavlink.mavutil),
  ``SigningConfig`` (:mod:`.signing`), ``discover(link, timeout_s)``.
* :mod:`.mission_client` — ``MissionClient(link, sysid, compid, ...)`` with ``upload``,
  ``download``, ``clear``, ``set_current``, ``upload_verified``; ``TransferReport``; raises
  ``UploadError``. The thin driver of the two pure machines below.
* :mod:`.mission_upload`, :mod:`.mission_download` — the mission protocol's upload and download as
  states and transitions (no sockets, threads or clocks); their events, commands and outcomes in
  :mod:`.mission_protocol`.
* :mod:`.readback` — ``verify_mission`` (a read-back against the mission sent, under each
  autopilot's known rewrites), ``as_transmitted``, ``item_from_message``.
* :mod:`.params` — ``read_params(link, sysid, compid, names)``, ``read_home(...)``.
* :mod:`.sim` — ``SimulatedFleet.start(n)``: MAVSDK MissionRawServer vehicles in child
  processes, answering parameter and home requests (:mod:`.sim_truth`); ``LossyProxy``
  (:mod:`.lossy_proxy`: loopback UDP with loss, duplicates, reordering).
* :mod:`.measure` — parallel-upload and loss-table measurements (``python -m``).
"""
