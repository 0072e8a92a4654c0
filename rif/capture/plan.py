"""Capture planning: the light positions the 2D-safe sampling bound asks for.

For a light spacing ``h`` (``dq = dr <= h``) bilinear interpolation errs by at most
``(dq^2 B2_q + dr^2 B2_r) / 8`` (docs/design.md); the bound spacing ``h_b`` makes that
exactly ``eps``, so a grid of spacings ``dq, dr`` errs by at most
``eps * (dq^2 B2_q + dr^2 B2_r) / (h_b^2 (B2_q + B2_r))``, which this module reports with
``B2_q = B2_r`` (the worst split for a square bound), i.e. ``eps * max(dq, dr)^2 / h_b^2``.
"""

from __future__ import annotations

import math


from rif.capture.lightfile import lp_to_world
from rif.core.field import LightGrid
from rif.errors import InputError
from rif.io.atomic import atomic_path


class PlanError(InputError):
    """A plan that cannot be made."""


def expected_error(grid: LightGrid, bound_spacing: float, tolerance: float) -> float:
    """The worst interpolation error in greylevels of ``grid`` under a bound spacing that
    meets ``tolerance`` greylevels (see the module doc)."""
    return tolerance * max(grid.dq, grid.dr) ** 2 / bound_spacing**2


def grid_for_budget(q_range: tuple, r_range: tuple, budget: int) -> LightGrid:
    """The grid with the smallest spacing (``max(dq, dr)``) covering both ranges whose
    light count is at most ``budget``."""
    if budget < 4:
        raise PlanError(f"--budget must be >= 4 (a 2x2 grid), not {budget}")
    # the optimum spacing is set by one axis: some (q or r span) / (n - 1)
    spans = (q_range[1] - q_range[0], r_range[1] - r_range[0])
    candidates = sorted({span / (n - 1) for span in spans for n in range(2, budget + 1)})
    for h in candidates:
        g = LightGrid.covering(q_range, r_range, h * (1 + 1e-12))
        if g.count <= budget:
            return g
    raise PlanError(f"--budget {budget} is too small for this extent")


def write_plan(lp_path, grid: LightGrid) -> list[str]:
    """Write the grid's lights as an ``.lp`` of positions (``.lp`` frame) and a CSV beside it
    (world frame); returns the files written. Image names are ``img_0000.jpg`` ... in
    row-major order (``j * nq + i``)."""
    from pathlib import Path

    lp_path = Path(lp_path)
    if lp_path.suffix.lower() != ".lp":
        raise PlanError(f"the plan must be written to a .lp file, not {lp_path}")
    pos = grid.positions().reshape(-1, 3)
    names = [f"img_{n:04d}.jpg" for n in range(len(pos))]
    lp = lp_to_world(pos) + 0.0  # + 0.0: no "-0"
    csv_path = lp_path.with_suffix(".csv")
    with atomic_path(lp_path) as tmp:
        tmp.write_text("\n".join([str(len(pos))] + [f"{n} {a:.9g} {b:.9g} {c:.9g}"
                                                    for n, (a, b, c) in zip(names, lp, strict=True)]) + "\n")
    with atomic_path(csv_path) as tmp:
        tmp.write_text("\n".join(["name,x,y,z"] + [f"{n},{a:.9g},{b:.9g},{c:.9g}" for n, (a, b, c)
                                                   in zip(names, pos + 0.0, strict=True)]) + "\n")
    return [str(lp_path), str(csv_path)]


def parse_extent(text: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """``Q0,Q1,R0,R1`` -> ``((q0, q1), (r0, r1))`` with ``q0 < q1`` and ``r0 < r1``."""
    try:
        q0, q1, r0, r1 = (float(x) for x in text.split(","))
    except ValueError:
        raise PlanError(f"--extent must be Q0,Q1,R0,R1, not {text!r}") from None
    if not (q0 < q1 and r0 < r1 and all(map(math.isfinite, (q0, q1, r0, r1)))):
        raise PlanError(f"--extent needs q0 < q1 and r0 < r1, not {text!r}")
    return (q0, q1), (r0, r1)


__all__ = ["expected_error", "grid_for_budget", "parse_extent", "write_plan"]
