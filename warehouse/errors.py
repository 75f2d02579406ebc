"""Errors of the warehouse: one type for every rejected write or unusable database file."""

from __future__ import annotations


class WarehouseError(Exception):
    """A write was rejected (constraint, probability sum, unknown table) or the database is unusable."""


class MissingWarehouseError(WarehouseError, FileNotFoundError):
    """A read-only connection was asked for a warehouse file that does not exist."""
