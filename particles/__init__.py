"""granular-fpb particle codes (ring MD, walls model, DSMC). Independent of :mod:`kinetic`."""

__version__ = "0.1.0"
