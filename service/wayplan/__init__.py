"""Wayplan: a stateless path-planning service for mobile robots."""

__version__ = "0.1.0"
