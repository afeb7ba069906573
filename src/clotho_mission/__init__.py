"""clotho-mission: flyable, time-deconflicted missions for fleets of fixed-wing UAVs.

Pipeline (data flows one way): scenario -> geo -> geometry -> planning -> timing -> mission
-> formats | mavlink -> cli.
"""

__version__ = "0.1.0"
