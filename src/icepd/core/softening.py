"""Softening bond laws: a bond with a tensile strength and a fracture energy.

The paper's bonds are brittle (prototype microelastic brittle, "pmb"): the
force grows linearly with the stretch up to the critical stretch of Eq 7 and
drops to zero there.  Eq 7 ties that critical stretch to the horizon
(``s0 ~ delta^-1/2``), so the strength of a brittle-bond specimen is set by
the grid, not by the ice (docs/strength.md).

A softening law gives every bond a strength stretch ``s0`` and a final
stretch ``sf``: per unit bond constant the force-stretch envelope is
``phi(s) = s`` up to ``s0``, then falls to zero at ``sf``:

- ``"bilinear"`` (Zaccariotto et al. 2015): linearly from ``(s0, s0)`` to ``(sf, 0)``;
- ``"trilinear"`` (Hobbs et al. 2022, pypd): steeply to ``(s1, beta s0)``, then
  linearly to ``(sf, 0)``, with ``beta`` = :data:`TRILINEAR_BETA` (0.25) and the
  kink where Hobbs et al. put it, ``s1 - s0 = (sf - s0) / gamma``,
  ``gamma = (3 + 2 beta) / (2 beta (1 - beta))``: the steep part then holds a
  fixed share (37.5%) of the softening energy, so the peak load of a notched
  specimen follows Gc (a kink fixed at a multiple of ``s0`` would hold an energy
  ~ f_t^2 delta / E instead, and notched strengths would follow the grid:
  docs/softening.md).

Both envelopes are ``phi = min(s, max(a1 - b1 s, a2 - b2 s))`` (two lines;
the bilinear law's second line is 0).  A bond stretched to ``h`` (its largest
stretch so far) unloads and reloads along the secant to the origin: the
factor on its elastic force is ``phi(h) / h = min(1, max(a1 / h - b1, a2 / h - b2))``,
clamped at 0.  In compression a softened bond keeps its full stiffness (the
crack faces close).

Every class's stretches are ``s0`` times the law's shape (``kink``, ``beta``,
``ratio = sf / s0``), so grain-boundary bonds (``s0_GB = gbc s0``) keep the
shape with ``gbc`` times the strength and ``gbc^2`` times the fracture energy.
Everything here is per unit bond constant and dimensionless (stretches);
multiply by ``c |xi| w V`` for the energy of a bond pair (J).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the bond laws a case may choose (``material.bond_law``)
BOND_LAWS = ("pmb", "bilinear", "trilinear")
SOFTENING_LAWS = ("bilinear", "trilinear")
#: trilinear law: the force at the kink, as a fraction of the peak (Hobbs et al. 2022)
TRILINEAR_BETA = 0.25
#: trilinear law: ``(sf - s0) / (s1 - s0)`` (Hobbs et al. 2022, after Yang et al.)
TRILINEAR_GAMMA = (3.0 + 2.0 * TRILINEAR_BETA) / (2.0 * TRILINEAR_BETA * (1.0 - TRILINEAR_BETA))


@dataclass(frozen=True)
class Shape:
    """The shape of a softening envelope in units of ``s0``.

    ``kink = s1 / s0`` and ``beta`` (force at the kink over the peak); the
    bilinear law has ``kink = ratio``, ``beta = 0``.  ``ratio = sf / s0``.
    """

    kink: float
    beta: float
    ratio: float

    @property
    def bilinear(self) -> bool:
        return self.beta == 0.0

    def area(self, s0):
        """Area under the envelope per unit c (the energy a bond takes to break), ``s0`` any shape."""
        s0 = np.asarray(s0, dtype=np.float64)
        if self.bilinear:
            return 0.5 * s0 * s0 * self.ratio
        k, b, r = self.kink, self.beta, self.ratio
        return 0.5 * s0 * s0 * (1.0 + (k - 1.0) * (1.0 + b) + (r - k) * b)

    def lines(self, s0):
        """``(a1, b1, a2, b2)``: the envelope's two softening lines ``phi = a - b s`` at strength stretch ``s0``."""
        s0 = np.asarray(s0, dtype=np.float64)
        k, beta, r = self.kink, self.beta, self.ratio
        if self.bilinear:
            return s0 * r / (r - 1.0), np.full_like(s0, 1.0 / (r - 1.0)), np.zeros_like(s0), np.zeros_like(s0)
        a1 = s0 * (k - beta) / (k - 1.0)
        b1 = (1.0 - beta) / (k - 1.0)
        a2 = beta * s0 * r / (r - k)
        b2 = beta / (r - k)
        return a1, np.full_like(s0, b1), a2, np.full_like(s0, b2)


def shape_for(law: str, s0: float, area: float) -> Shape:
    """The shape of ``law`` ("bilinear" or "trilinear") whose envelope area at strength stretch ``s0``
    is ``area`` (per unit c).  Its ratio may be <= kink (no valid law): the caller checks."""
    if law == "bilinear":
        ratio = 2.0 * area / (s0 * s0)
        return Shape(kink=ratio, beta=0.0, ratio=ratio)
    if law != "trilinear":
        raise ValueError(f"unknown softening law {law!r}; one of {SOFTENING_LAWS}")
    b, g = TRILINEAR_BETA, TRILINEAR_GAMMA
    # area = s0^2 / 2 + s0 L ((1 + b) / g + b (1 - 1 / g)) / 2 with L = sf - s0 and s1 = s0 + L / g
    span = (2.0 * area / (s0 * s0) - 1.0) / ((1.0 + b) / g + b * (1.0 - 1.0 / g))  # L / s0
    return Shape(kink=1.0 + span / g, beta=b, ratio=1.0 + span)


def minimum_area_factor(law: str) -> float:
    """The envelope area, in units of ``s0^2 / 2``, below which ``law`` has no softening (sf <= s0): 1 for
    both laws (the trilinear kink lies between s0 and sf)."""
    if law not in SOFTENING_LAWS:
        raise ValueError(f"unknown softening law {law!r}; one of {SOFTENING_LAWS}")
    return 1.0


def kernel_tables(s0_table: np.ndarray, shape: Shape) -> tuple[np.ndarray, ...]:
    """The per-class tables the force kernel's softening law reads.

    ``s0_table`` (C,): each class's strength stretch (inf: unbreakable or no bond).
    Returns ``(sf_table, a1, b1, a2, b2, work)``: the stretch at which a bond breaks,
    the two lines of :meth:`Shape.lines`, and twice the envelope area (so that
    ``qe c work`` is the energy a broken pair dissipated).  Unbreakable classes get
    ``sf = a1 = inf`` and zeros: factor 1 for ever.
    """
    s0 = np.asarray(s0_table, dtype=np.float64)
    finite = np.isfinite(s0)
    s0f = np.where(finite, s0, 1.0)
    a1, b1, a2, b2 = shape.lines(s0f)
    sf = np.where(finite, shape.ratio * s0f, np.inf)
    work = np.where(finite, 2.0 * shape.area(s0f), 0.0)
    return (
        sf,
        np.where(finite, a1, np.inf),
        np.where(finite, b1, 0.0),
        np.where(finite, a2, 0.0),
        np.where(finite, b2, 0.0),
        work,
    )


def envelope(h, s0, shape: Shape) -> np.ndarray:
    """The force per unit c on the envelope at stretch ``h`` (elementwise; ``s0`` finite)."""
    h = np.asarray(h, dtype=np.float64)
    a1, b1, a2, b2 = shape.lines(np.broadcast_to(np.asarray(s0, dtype=np.float64), h.shape))
    soft = np.maximum(a1 - b1 * h, a2 - b2 * h)
    return np.where(h <= s0, h, np.clip(soft, 0.0, None))


def dissipated_work(h, s0, shape: Shape) -> np.ndarray:
    """Energy per unit c a softening bond has dissipated at largest stretch ``h`` (elementwise).

    The work along the envelope up to ``h`` less what the secant gives back on
    unloading, ``phi(h) h / 2``: 0 up to ``s0``, all of :meth:`Shape.area` from ``sf`` on.
    ``s0`` finite (the caller leaves out unbreakable classes).
    """
    h = np.asarray(h, dtype=np.float64)
    s0 = np.broadcast_to(np.asarray(s0, dtype=np.float64), h.shape)
    s1 = shape.kink * s0
    sf = shape.ratio * s0
    hc = np.clip(h, s0, sf)
    phi = envelope(hc, s0, shape)
    # work along the envelope: the rise, then trapezoids of the two softening lines
    on_first = np.minimum(hc, s1)
    phi_first = envelope(on_first, s0, shape)
    work = 0.5 * s0 * s0 + 0.5 * (s0 + phi_first) * (on_first - s0)
    beyond = np.maximum(hc - s1, 0.0)
    work = work + np.where(beyond > 0.0, 0.5 * (envelope(s1, s0, shape) + phi) * beyond, 0.0)
    return np.where(h > s0, work - 0.5 * phi * hc, 0.0)


def characteristic_length(E: float, Gc: float, tensile_strength: float) -> float:
    """Hillerborg's characteristic length ``l_ch = E Gc / f_t^2`` (m): the size of the fracture process
    zone's scale; ``E``, ``f_t`` in Pa, ``Gc`` in J/m^2."""
    return E * Gc / tensile_strength**2


def horizon_limit(E: float, Gc: float, tensile_strength: float, cut_factor: float, law: str) -> float:
    """The largest horizon (m) for which ``law`` has a tail (``sf`` beyond the kink) at ``s0 = f_t / E``.

    ``cut_factor``: the lattice's cut energy per unit crack area divided by
    ``E``, the horizon and the envelope area (dimensionless; about the same at
    any horizon for a given ``delta / dx``; ``9 / (2 pi)`` in the continuum).  The
    envelope area ``Gc / (cut_factor E delta)`` must exceed
    ``minimum_area_factor * s0^2 / 2``: ``delta < 2 E Gc / (cut_factor m f_t^2)``, about
    1.4 ``l_ch`` (``l_ch = E Gc / f_t^2``, Hillerborg's characteristic length).
    """
    return 2.0 * E * Gc / (cut_factor * minimum_area_factor(law) * tensile_strength**2)


#: teeth of the saw-tooth that replaces a softening envelope in the quasi-static solver (default)
SAW_TEETH = 16


def saw_tooth(shape: Shape, teeth: int = SAW_TEETH) -> tuple[np.ndarray, np.ndarray]:
    """The saw-tooth of ``shape`` for the sequentially linear (quasi-static) solver, in units of ``s0``.

    Rots' sequentially linear analysis replaces a softening law by a series of
    linear "teeth": tooth ``n`` has stiffness factor ``g[n]`` (``g[0] = 1``) and
    fails at stretch ``tau[n] s0``, where the bond drops to tooth ``n + 1``; after
    the last tooth it breaks.  Each tooth's failure point lies on the envelope
    (``g[n] tau[n] = phi(tau[n])``: the peak is exactly the strength, tooth 0
    fails at ``s0``), the teeth fall on points spaced evenly in stretch along each
    softening line (a quarter of them on the trilinear law's steep line), and the
    softening part of the envelope is stretched by the factor that makes the
    teeth's dissipated energy ``sum_n (g[n] - g[n+1]) tau[n]^2 / 2`` equal the
    envelope's area (Gc exactly, as the dynamic law; the saw-tooth lies below the
    envelope, so the factor is >= 1 and tends to 1 with more teeth).

    Returns ``(tau, g)``, each (teeth,) float64.
    """
    from scipy.optimize import brentq

    if teeth < 2:
        raise ValueError(f"a saw-tooth needs at least 2 teeth, got {teeth}")
    if shape.bilinear:
        points = np.linspace(1.0, shape.ratio, teeth + 1)[1:-1]
    else:
        steep = max(1, teeth // 4)
        points = np.concatenate(
            [
                np.linspace(1.0, shape.kink, steep + 1)[1:],
                np.linspace(shape.kink, shape.ratio, teeth - steep + 1)[1:-1],
            ]
        )

    def teeth_at(scale: float) -> tuple[np.ndarray, np.ndarray]:
        tau = np.concatenate([[1.0], 1.0 + scale * (points - 1.0)])
        g = np.concatenate([[1.0], envelope(points, 1.0, shape) / tau[1:]])  # phi(points) at the stretched tau
        return tau, g

    def dissipated(scale: float) -> float:
        tau, g = teeth_at(scale)
        return float(np.sum(0.5 * (g - np.append(g[1:], 0.0)) * tau * tau))

    area = float(shape.area(1.0))
    scale = brentq(lambda a: dissipated(a) - area, 1.0, 4.0, xtol=1e-14, rtol=1e-13)
    return teeth_at(scale)
