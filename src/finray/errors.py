"""Errors raised for bad input; the CLI prints them without a traceback."""


class FinrayError(Exception):
    """Base class of all errors finray raises for bad input."""


class ModelError(FinrayError, ValueError):
    """An inconsistent multibody model (topology, inertia, hinge, motion law)."""


class CaseError(FinrayError, ValueError):
    """An unknown case name or a bad case parameter."""
