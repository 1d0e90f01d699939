"""Every numerical tolerance of ncsbdd, each with the reason for its value.

They are decisions of the semantics (DESIGN.md Sec. 1, 2 and 5), so they live in one place; a
module that compares floats imports its tolerance from here rather than writing its own `1e-9`.
"""

from __future__ import annotations

__all__ = ["GRID_RTOL", "RATIO_TOL", "LABEL_TOL", "MEET_TOL", "REPORT_TOL", "BOX_RTOL", "RECORD_RTOL",
           "RECORD_ATOL"]

#: grid bounds (DESIGN.md Sec. 1): relative, so that `1 / 2e-4` counts as exactly 5000 while a
#: true fraction of a step (at least 1e-6 of it on any grid a machine can hold) does not
GRID_RTOL = 1e-9

#: hold counts (Sec. 2): `Delta / tau` within this of an integer counts as that integer; the
#: timing sums a handful of decimal inputs, whose rounding is about 1e-15 relative
RATIO_TOL = 1e-9

#: labels are closed sets (Sec. 5), tested with this absolute slack: a grid point computed as
#: `8 * 0.1 = 0.8000000000000002` lies in `[-0.8, 0.8]`; far below any grid step in use (>= 1e-6)
LABEL_TOL = 1e-9

#: a growth-bound box meets a closed cell it touches within this fraction of `mu_x`: the box ends
#: are sums of a few products of floats, exact to about 1e-15 relative
MEET_TOL = 1e-9

#: a simulation's bound checks (deviation against the guarantee, realized timing against the
#: modelled bounds) forgive this much: the integrator runs at `rtol = 1e-9`
REPORT_TOL = 1e-9

#: a real sample lies in its growth-bound box within `BOX_RTOL * (1 + |centre|)`: ten times the
#: closed loop's integrator tolerance, so a failure is the model's, not the integrator's
BOX_RTOL = 1e-8

#: a saved artefact's record of its problem (fingerprint, L(u)) matches the problem within these:
#: the same numbers recomputed on another machine, not a changed problem
RECORD_RTOL = 1e-9
RECORD_ATOL = 1e-12
