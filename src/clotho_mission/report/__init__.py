"""Human-readable results: path and deconfliction plots (PNG) and the timing report tables."""
