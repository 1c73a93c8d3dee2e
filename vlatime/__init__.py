"""vlatime: how fast and how fluently a VLA policy runs, before you deploy it."""

__version__ = "0.1.0"
