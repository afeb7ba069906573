"""The fleet: its file, parallel upload + verify of every mission, and the release from the holds."""
