"""Errors of the estimation package (part of the one :class:`~sava_ros.errors.SavaError` hierarchy)."""

from __future__ import annotations

from sava_ros.errors import SavaError


class EstimationError(SavaError, ValueError):
    """The estimator cannot be built or fed as asked (unknown channel, non-finite valve areas)."""
