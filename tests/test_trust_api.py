"""The Python API as a REPL user meets it: a clean ``dir(swarmfield)`` and ``simulate()``
without ``out`` leaving nothing behind."""

from __future__ import annotations

import gc
import subprocess
import sys
from pathlib import Path

import swarmfield as sf

SMALL = {
    "name": "api",
    "duration": 0.5,
    "swarm": {"vehicle": "point", "positions": [[12.0, 0.0], [-12.0, 0.0], [0.0, 12.0]]},
}


def test_dir_shows_the_api_and_no_typing_names():
    code = "import swarmfield; print(' '.join(dir(swarmfield)))"
    names = set(
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.split()
    )
    assert {"Simulation", "Result", "Scenario", "simulate", "load_scenario"} <= names
    assert {"FeasibilityWarning", "__version__"} <= names
    assert not names & {"Any", "Path", "TYPE_CHECKING", "annotations"}
    for name in sf.__all__:
        assert getattr(sf, name) is not None


def test_simulate_without_out_keeps_a_working_result_then_cleans_up():
    res = sf.simulate(SMALL, plots=False)
    d = Path(res.run_dir)
    assert d.is_dir()
    assert res.metrics["final_alive_count"] == 3
    assert len(res.to_pandas()) == 3 * 6
    kept = res.save(d.parent / f"{d.name}-kept")
    del res
    gc.collect()
    assert not d.exists()  # the temporary run went with its Result …
    assert (kept / "metrics.json").is_file()  # … and the saved copy stays
    import shutil

    shutil.rmtree(kept)


def test_simulate_without_out_leaves_nothing_after_exit(tmp_path):
    code = (
        "import swarmfield as sf; "
        f"r = sf.simulate({SMALL!r}); print(r.run_dir); "
        "assert (r.run_dir / 'formation.png').is_file()"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    d = Path(out.stdout.strip())
    assert d.name.startswith("swarmfield-") and not d.exists()


def test_a_failed_simulate_without_out_leaves_nothing(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    try:
        sf.simulate({**SMALL, "dt": -1.0})
    except Exception as exc:  # noqa: BLE001 (the scenario error itself is tested elsewhere)
        assert "dt" in str(exc)
    assert list(tmp_path.iterdir()) == []
