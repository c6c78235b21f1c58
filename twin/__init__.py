"""twin: a digital twin of multi-speed electric-vehicle transmissions, built on MuJoCo."""

__version__ = "0.1.0"
