"""Adapters at the edge: files and middleware in, records out. They depend on the core."""
