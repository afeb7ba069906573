"""The companion-computer daemon beside one autopilot (``clotho-mission daemon``): a face, like cli.

:mod:`.lifecycle` is its pure state machine; :mod:`.timekeeper` the seam for the time-keeping
controller; the rest are adapters (config, inbox, HTTP API, state and command log, the vehicle).
"""
