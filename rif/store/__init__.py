"""Compressed field storage."""
