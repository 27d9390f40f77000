"""cagetrack: cage-based tracking of performance animation (Savoye & Franco 2010)."""

__version__ = "0.1.0"
