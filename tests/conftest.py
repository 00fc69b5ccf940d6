"""Shared pytest configuration: non-interactive matplotlib for every test."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
