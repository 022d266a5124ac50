"""Tracks: map_server maps with their centerlines, and generated tracks."""
