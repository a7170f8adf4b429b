"""Decentralised swarms: limited sensing, imperfect communication, leaders and followers.

The paper's method is centralised: every robot knows every other robot and the formation
centre exactly. With a :class:`SensingParams` a robot instead

- hears the broadcast of another robot only within ``range`` ft, ``delay`` s late, each
  message lost with probability ``loss``; the broadcast position carries a Gaussian error of
  ``noise`` ft (per robot and step, the same for every listener: a positioning error, e.g.
  of GPS); avoidance (eq. 9–11) acts on what is heard only;
- with ``estimated`` centre, keeps its own estimate of the formation's centre, velocity and
  heading and drives its fields around it; only the leader (the first live robot of the
  leader list) knows the reference; the others update their estimates by consensus on the
  estimates they hear (:mod:`.consensus`).

Noise and loss come from :mod:`.rng`, a counter-based generator keyed from the run's seed, so
a run is the same for any thread count and resumes bit for bit. The compiled step that carries
all this is :mod:`swarmfield.compiled.sensed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmfield._jit import record, table

#: Columns of a robot's estimate: centre (ft), centre velocity (ft/s), heading (unit vector).
ESTIMATE_COLUMNS = ("cx", "cy", "cz", "wx", "wy", "wz", "hx", "hy")
N_EST = len(ESTIMATE_COLUMNS)
#: Streams of the counter-based generator.
STREAM_LOSS, STREAM_NOISE = 0, 1


@dataclass(frozen=True, slots=True)
class SensingParams:
    """What each robot perceives (lengths ft, times s, gains 1/s); see the module docstring.

    ``range`` None: unlimited. ``delay_steps``: the delay in steps of the run's dt.
    ``leaders``: robot ids in order of succession (``estimated`` only). ``key``: the counter
    generator's key (from the run's seed).
    """

    range: float | None = None
    noise: float = 0.0
    delay_steps: int = 0
    loss: float = 0.0
    estimated: bool = False
    gain_center: float = 2.0
    gain_velocity: float = 2.0
    gain_heading: float = 2.0
    leaders: tuple[int, ...] = ()
    key: int = 0

    def __post_init__(self) -> None:
        if self.range is not None and not (math.isfinite(self.range) and self.range > 0):
            raise ValueError(f"range: must be a finite number > 0 ft or None; got {self.range!r}")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"noise: must be a finite number >= 0 ft; got {self.noise!r}")
        if not (isinstance(self.delay_steps, int) and 0 <= self.delay_steps <= 1000):
            raise ValueError(f"delay_steps: must be 0 to 1000; got {self.delay_steps!r}")
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"loss: must be in [0, 1); got {self.loss!r}")
        if self.estimated and not self.leaders:
            raise ValueError("an estimated centre needs at least one leader id")

    @property
    def slots(self) -> int:
        """Steps of history kept: the delay plus the present."""
        return self.delay_steps + 1


SENSING_DTYPE = np.dtype(
    [
        ("key", "u8"), ("delay", "i8"), ("delay_s", "f8"), ("slots", "i8"), ("noise", "f8"),
        ("loss", "f8"),
        ("range2", "f8"), ("estimated", "i8"), ("gain_c", "f8"), ("gain_w", "f8"),
        ("gain_h", "f8"), ("lead", "f8"), ("attract_moving", "i8"), ("path", "i8"),
        ("slack", "f8"),
    ],
    align=True,
)  # fmt: skip


def sensing_table(
    params: SensingParams,
    *,
    lead: float,
    attract_moving: bool,
    path: bool,
    slack: float,
    dt: float = 0.0,
) -> np.ndarray:
    """The (1,) :data:`SENSING_DTYPE` table the sensed step reads.

    ``slack`` (ft) widens the cell list's screening: a robot's own position now differs from
    its broadcast by at most its travel over the delay plus its noise.
    """
    r = record(SENSING_DTYPE)
    r.key = np.uint64(params.key)
    r.delay, r.slots = params.delay_steps, params.slots
    r.delay_s = params.delay_steps * dt
    r.noise, r.loss = params.noise, params.loss
    r.range2 = math.inf if params.range is None else params.range**2
    r.estimated = int(params.estimated)
    r.gain_c, r.gain_w, r.gain_h = params.gain_center, params.gain_velocity, params.gain_heading
    r.lead, r.attract_moving, r.path = lead, int(attract_moving), int(path)
    r.slack = slack
    return table(SENSING_DTYPE, [r])


def leader_row(params: SensingParams, ids: np.ndarray, alive: np.ndarray) -> int:
    """Row of the leader: the first live robot of ``params.leaders`` (−1 when none is left)."""
    for i in params.leaders:
        k = int(np.searchsorted(ids, i))
        if k < ids.size and ids[k] == i and alive[k]:
            return k
    return -1


def leader_id(params: SensingParams, ids: np.ndarray, alive: np.ndarray) -> int:
    """Id of the leader (−1 when none is left)."""
    k = leader_row(params, ids, alive)
    return -1 if k < 0 else int(ids[k])


def initial_estimates(positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Estimates (n, 8) of robots that know nothing yet: the centre where they are, at rest,
    the heading they face."""
    n = positions.shape[0]
    est = np.zeros((n, N_EST))
    est[:, : positions.shape[1]] = positions
    est[:, 6] = np.cos(headings)
    est[:, 7] = np.sin(headings)
    return est


__all__ = [
    "ESTIMATE_COLUMNS",
    "N_EST",
    "SENSING_DTYPE",
    "SensingParams",
    "initial_estimates",
    "leader_id",
    "leader_row",
    "sensing_table",
]
