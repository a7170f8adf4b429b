"""A run's figure in a Jupyter notebook.

``Result._repr_png_`` returns :func:`result_png` (the Fig. 4-style plot), so a ``Result`` as
the last expression of a cell shows its figure. The viewer embedded in a cell is
:func:`swarmfield.viewer.notebook.view` (``Result.view()``).
"""

from __future__ import annotations

import io
from typing import Any


def figure_png(figure: Any, dpi: float = 100.0) -> bytes:
    """A matplotlib figure as PNG bytes (no GUI backend)."""
    buf = io.BytesIO()
    figure.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def result_png(result: Any, dpi: float = 100.0) -> bytes:
    """The figure of a :class:`swarmfield.Result` (its ``plot()``) as PNG bytes."""
    return figure_png(result.plot().figure, dpi=dpi)
