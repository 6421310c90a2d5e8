"""The one exception of the bag tools."""

from __future__ import annotations


class BagError(Exception):
    """A bag cannot be written, read or repaired; the message says which bag and why, in one line."""
