"""How long the service waits for a client to send its request: the head, then the body.

These two values belong in :class:`api.settings.Settings`; until they move there they are read
here, from the same ``HIIKA_*`` environment, by their own small settings object.
"""

from __future__ import annotations

from functools import lru_cache

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class ReadTimeouts(BaseSettings):
    """Read timeouts; every field is read from ``HIIKA_<FIELD>`` (case-insensitive).

    Attributes:
        header_timeout_s: Time a connection may take to send a complete request head (request
            line and headers), counted from the connection's opening or from the end of the
            previous response on it [s]. Past it the server answers 408 and closes (a connection
            that has sent nothing is closed without an answer).
        body_timeout_s: Time a request may take to send its complete body, counted from the end
            of its head [s]. Past it the service answers 408 and closes the connection.
    """

    model_config = SettingsConfigDict(env_prefix="HIIKA_", extra="ignore", frozen=True)

    header_timeout_s: float = Field(default=10.0, gt=0, le=3600)
    body_timeout_s: float = Field(default=30.0, gt=0, le=3600)


@lru_cache(maxsize=1)
def get_read_timeouts() -> ReadTimeouts:
    """The read timeouts read once from the environment (tests pass their own)."""
    return ReadTimeouts()
