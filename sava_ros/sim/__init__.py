"""Stepping and simulation: one stepping function, a loop, and a result object."""
