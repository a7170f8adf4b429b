"""Where is the centre? The consensus tracker each follower runs on its neighbours' estimates.

With ``sensing.center = "estimated"`` only the leader knows the reference (the virtual centre,
its velocity and the formation's heading); every other robot keeps its own estimate and drives
its fields around it. Each step a follower i moves its estimate with the velocity it believes
the centre has and toward the average of the estimates it heard:

    ĉ_i ← ĉ_i + dt·( ŵ_i + γ_c · mean_j (ĉ_j − ĉ_i) )       centre (ft)
    ŵ_i ← ŵ_i + dt·γ_w · mean_j (ŵ_j − ŵ_i)                 centre velocity (ft/s)
    ĥ_i ← unit( ĥ_i + dt·γ_h · mean_j (ĥ_j − ĥ_i) )         heading (unit vector, x–y)

over the neighbours j whose messages arrived this step (within ``sensing.range``, not lost,
``sensing.delay`` τ old); a message's centre is carried forward over the delay with its own
velocity, ĉ_j + τ·ŵ_j, so a late message about a moving centre is not a biased one. The
leader's estimate is the reference itself. This is the consensus
algorithm with a time-varying reference state of Ren ("Multi-vehicle consensus with a
time-varying reference state", Systems & Control Letters 56, 2007; Ren & Beard, *Distributed
Consensus in Multi-vehicle Cooperative Control*, Springer 2008, ch. 3) in its second-order,
leader-anchored form: while the message graph holds a path from the leader to every robot, the
velocity estimates converge to the centre's velocity and the centre estimates to the centre,
the errors decaying like first-order consensus (rate ~ γ_c, γ_w). Each mean is normalised by
the number of messages heard, so dt·γ < 1 keeps the update stable for any neighbourhood.
"""

from __future__ import annotations

from swarmfield import _math as fm
from swarmfield._jit import scalar


@scalar
def consensus_step(c, w, h, sum_c, sum_w, sum_h, count, dt, gain_c, gain_w, gain_h):
    """One follower's update; c, w (3-tuples, ft, ft/s), h (2-tuple, a unit vector), the sums
    of the neighbours' differences (ĉ_j − ĉ_i etc.) and how many were heard. Returns (c, w, h).
    """
    if count > 0:
        k = 1.0 / count
        cx = c[0] + dt * (w[0] + gain_c * sum_c[0] * k)
        cy = c[1] + dt * (w[1] + gain_c * sum_c[1] * k)
        cz = c[2] + dt * (w[2] + gain_c * sum_c[2] * k)
        wx = w[0] + dt * gain_w * sum_w[0] * k
        wy = w[1] + dt * gain_w * sum_w[1] * k
        wz = w[2] + dt * gain_w * sum_w[2] * k
        hx = h[0] + dt * gain_h * sum_h[0] * k
        hy = h[1] + dt * gain_h * sum_h[1] * k
        n = fm.sqrt(hx * hx + hy * hy)
        if n > 0.0:
            hx, hy = hx / n, hy / n
        else:
            hx, hy = h[0], h[1]
        return (cx, cy, cz), (wx, wy, wz), (hx, hy)
    return (c[0] + dt * w[0], c[1] + dt * w[1], c[2] + dt * w[2]), w, h
