"""Fleet upload: the fleet file, and uploading + verifying every vehicle's mission in parallel."""
