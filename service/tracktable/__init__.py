"""The track table's implementation, split by responsibility; the public API is :mod:`service.tracks`."""
