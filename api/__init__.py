"""The HTTP service: FastAPI endpoints for IK, FK and planning."""

from .app import create_app
from .settings import Settings, get_settings

__all__ = ["Settings", "create_app", "get_settings"]
