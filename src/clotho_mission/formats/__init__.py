"""File formats at the pipeline's edge: scenario-independent readers and writers.

``OUTPUT_KINDS`` lives here, free of heavy imports, so command-line parsers can offer it cheaply.
"""

#: the ground-station files a fleet plan can be exported as (formats.outputs writes them)
OUTPUT_KINDS = ("plan", "waypoints", "geojson")
