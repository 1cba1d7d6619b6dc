"""Errors raised by the kinematics package: one base class, subclasses carry their data."""

from __future__ import annotations


class HiikaError(ValueError):
    """Base class of every error raised by :mod:`hiika`."""


class UnknownRobot(HiikaError):
    """A preset name that is not shipped with the package."""

    def __init__(self, name: str, known: list[str]) -> None:
        self.name, self.known = name, known
        super().__init__(f"unknown robot {name!r}; known presets: {', '.join(known)}")


class InvalidRobot(HiikaError):
    """A robot description that is malformed or outside the family HIIKA solves."""

    def __init__(self, field: str, reason: str) -> None:
        self.field, self.reason = field, reason
        super().__init__(f"invalid robot ({field}): {reason}")


class InvalidPose(HiikaError):
    """A target pose that is not a finite rigid transform."""

    def __init__(self, index: int | None, reason: str) -> None:
        self.index, self.reason = index, reason
        where = "pose" if index is None else f"pose {index}"
        super().__init__(f"{where} is invalid: {reason}")


class InvalidJoints(HiikaError):
    """A joint vector of the wrong shape or with non-finite values."""

    def __init__(self, index: int | None, reason: str) -> None:
        self.index, self.reason = index, reason
        where = "joint vector" if index is None else f"joint vector {index}"
        super().__init__(f"{where} is invalid: {reason}")


class DeadlinePassed(HiikaError):
    """The deadline given to :func:`solve_ik` passed before the batch was solved.

    Attributes:
        solved: Poses solved when it was noticed.
    """

    def __init__(self, solved: int) -> None:
        self.solved = solved
        super().__init__(f"the IK deadline passed after {solved} poses")
