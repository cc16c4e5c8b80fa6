"""Exact building blocks of the reference solver: robust safety test, inner worst case."""
