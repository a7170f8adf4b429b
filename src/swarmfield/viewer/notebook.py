"""The viewer in a Jupyter notebook: ``Result.view()`` returns :func:`view`, an object whose
``_repr_html_`` embeds the viewer page (:func:`swarmfield.viewer.viewer_html`) in an iframe,
self-contained like the file ``swarmfield view`` writes.
"""

from __future__ import annotations

import html
from pathlib import Path

#: Height (px) of the embedded viewer.
VIEW_HEIGHT = 820


class ViewerFrame:
    """The viewer page of a run, shown inline by Jupyter (``_repr_html_``: an iframe whose
    ``srcdoc`` is the whole page) and saved with :meth:`save`."""

    def __init__(self, page: str, height: int = VIEW_HEIGHT) -> None:
        self.html = page
        self.height = int(height)

    def _repr_html_(self) -> str:
        return (
            f'<iframe srcdoc="{html.escape(self.html, quote=True)}" '
            f'style="width: 100%; height: {self.height}px; border: 0" '
            'title="swarmfield viewer"></iframe>'
        )

    def save(self, path: str | Path) -> Path:
        """Write the page to ``path`` (atomically) and return it."""
        from swarmfield.record.atomic import atomic_write_text

        atomic_write_text(path, self.html)
        return Path(path)


def view(run_dir: str | Path, height: int = VIEW_HEIGHT) -> ViewerFrame:
    """The viewer of the run in ``run_dir``, for display in a notebook."""
    from swarmfield.viewer import viewer_html

    return ViewerFrame(viewer_html(run_dir), height=height)
