"""Shared test set-up: ``tests/helpers.py`` importable as ``helpers`` from every test file."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
