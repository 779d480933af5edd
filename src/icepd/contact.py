"""Ice against rigid indenters: contact set-up and checks, the per-step force, histories, measures.

Contact is a second force contribution of the explicit solver: after the
bond forces of a step, :meth:`ContactForce.apply` adds the penalty force
densities of every indenter (:func:`icepd.kernels.contact.contact_forces`) to
the real nodes.  Only real nodes touch a body (virtual layers never do).

Defaults and the formulas behind them (README 'Ice against structures'):

- contact distance ``d_c = dx / 2``: a node stands for its cell, whose face
  lies dx/2 from it, so a body touches the ice when it touches the cells;
- penalty ``k = max(K, rho (4 v_a / d_c)^2)`` (N/m^4: force density per metre
  of overlap), with ``K = max_i sum_j V_j c_ij / |xi_ij|`` the nodes' bond
  stiffness (the sum of the Silling-Askari bound; about 18 E / delta^2 for the
  isotropic PMB law) and ``v_a`` the approach speed (the largest indenter
  speed plus the sheet's initial speed plus the largest edge speed).  With
  ``k >= K`` an ice node held by its bonds overlaps about (stress / E) dx / 2,
  far below d_c; with ``k >= rho (4 v_a / d_c)^2`` even an unbonded node
  arriving at ``v_a`` stops within d_c / 4 (``v sqrt(rho / k)``): no node can
  pass through a body;
- time step: the contact adds k to every node's stiffness, so the bound is
  ``sqrt(2 rho / (K + k))`` (1/sqrt(2) of the bonds' bound with the default
  k = K); a body must move less than d_c / 2 per step.

Energy: the work of the indenters on the ice, ``sum_n (F_{n-1} + F_n) / 2 .
(s_n - s_{n-1})`` (F the contact force on the ice, s the body's
displacement), joins the external work; the contact (penalty) energy
``sum k V g^2 / 2`` and the friction loss are their own history entries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .case import Case, CaseError
from .kernels.contact import ROW_FIELDS, contact_forces, self_contact_forces
from .rigid import CIRCLE, Indenter, indenters_of

#: default contact distance in grid spacings
DISTANCE_FACTOR = 0.5
#: the default penalty stops an unbonded node arriving at the approach speed within d_c / SPEED_MARGIN
SPEED_MARGIN = 4.0
#: ice-ice contact: default radius in grid spacings (Peridigm's short-range force uses 0.9 dx) ...
SELF_DISTANCE_FACTOR = 0.9
#: ... and the penalty per pair, k / SELF_PAIRS: SELF_PAIRS close partners together add k
SELF_PAIRS = 8
#: the nodes taking part in ice-ice contact (those with a broken bond) are found every SELF_REFRESH steps
SELF_REFRESH = 10


@dataclass(frozen=True)
class ContactSetup:
    """The contact of a model: indenters, penalty, distance, the nodes that take part.

    Attributes:
        indenters: the rigid bodies
        stiffness: penalty k (N/m^4); ``stiffness_given``: from the case, not the default
        distance: contact distance d_c (m)
        mu: Coulomb friction coefficient
        bond_stiffness: K = max_i sum_j V_j c_ij / |xi_ij| (N/m^4)
        approach_speed: v_a (m/s), see module docstring
        active: (NY, NX) uint8, 1 on the real nodes
        x_first, y_first, dx: coordinates of grid column/row 0 and the spacing (m)
        volume: node volume (m^3); thickness: plate thickness h (m); density: rho (kg/m^3)
    """

    indenters: tuple[Indenter, ...]
    stiffness: float
    stiffness_given: bool
    distance: float
    mu: float
    bond_stiffness: float
    approach_speed: float
    active: np.ndarray
    x_first: float
    y_first: float
    dx: float
    volume: float
    thickness: float
    density: float
    self_contact: bool = False
    self_distance: float = 0.0
    lattice: object = None  # for ice-ice contact: the lattice and the (live) bond set
    bonds: object = None

    @property
    def penalties(self) -> int:
        """How many times k adds to a node's stiffness: once for the indenters, once (as
        SELF_PAIRS pairs of k / SELF_PAIRS) for ice-ice contact."""
        return int(bool(self.indenters)) + int(self.self_contact)

    def stable_time_step(self, density: float) -> float:
        """sqrt(2 rho / (K + p k)) (s): the Silling-Askari bound with the penalties added (p = :attr:`penalties`)."""
        return math.sqrt(2.0 * density / (self.bond_stiffness + self.penalties * self.stiffness))

    def time_step_error(self, dt: float, density: float) -> str | None:
        """Why ``dt`` is too large with this contact (a message naming the key), or None."""
        bound = self.stable_time_step(density)
        bond_bound = math.sqrt(2.0 * density / self.bond_stiffness)
        if bound < dt <= bond_bound:
            p = self.penalties
            k_max = (2.0 * density / dt ** 2 - self.bond_stiffness) / p
            form = "k" if p == 1 else f"{p} k"
            return (f"contact.stiffness: {self.stiffness:.4g} N/m^4 makes solver.dt = {dt:.4g} s unstable: with "
                    f"contact the bound is sqrt(2 rho / (K + {form})) = {bound:.4g} s (K = {self.bond_stiffness:.4g} N/m^4, "
                    f"the bonds' node stiffness); choose contact.stiffness <= {k_max:.3g} or solver.dt <= {bound:.3g}")
        for ind in self.indenters:
            step = float(np.hypot(*ind.velocity)) * dt
            if step > 0.5 * self.distance:
                return (f"solver.dt: {ind.label} moves {step:.3g} m per step, more than half the contact distance "
                        f"({0.5 * self.distance:.3g} m); choose solver.dt <= {0.5 * self.distance / (step / dt):.3g}")
        return None


def approach_speed(case: Case) -> float:
    """v_a (m/s): largest indenter speed + the sheet's initial speed + the largest edge speed."""
    v_ind = max((float(np.hypot(*s.velocity)) for s in case.indenter), default=0.0)
    iv = case.solver.initial_velocity
    v_ice = float(np.hypot(*iv)) if iv is not None else 0.0
    v_edge = max((abs(bc.value) for bc in case.bc if bc.type == "velocity" and bc.value is not None), default=0.0)
    return v_ind + v_ice + v_edge


def build_contact(case: Case, lattice, bond_time_step: float, density: float, bonds=None) -> ContactSetup | None:
    """The contact of ``case`` on ``lattice`` (None without indenters and ice-ice contact);
    ``bonds`` (the model's bond set) is needed for ice-ice contact.

    Raises :class:`CaseError` when a body lies within the contact distance of
    a node at t = 0, or when a given penalty is too soft for the approach speed.
    """
    spec = case.contact
    self_contact = spec is not None and spec.self_contact
    if not case.indenter and not self_contact:
        return None
    dx = lattice.dx
    distance = float(spec.distance) if spec is not None and spec.distance is not None else DISTANCE_FACTOR * dx
    bond_k = 2.0 * density / bond_time_step ** 2
    v_a = approach_speed(case)
    speed_k = density * (SPEED_MARGIN * v_a / distance) ** 2
    given = spec is not None and spec.stiffness is not None
    if given:
        k = float(spec.stiffness)
        k_min = density * (2.0 * v_a / distance) ** 2
        if k < k_min:
            raise CaseError(f"contact.stiffness: {k:.4g} N/m^4 is too soft for the approach speed {v_a:.3g} m/s: an "
                            f"unbonded node would go deeper than half the contact distance (v sqrt(rho / k) > d_c / 2); "
                            f"use contact.stiffness >= {k_min:.3g}")
    else:
        k = max(bond_k, speed_k)
    indenters = indenters_of(case)
    x, y = lattice.coordinates
    real = lattice.real
    for ind in indenters:
        d, _, _ = ind.signed_distance(x[real], y[real], 0.0)
        j = int(np.argmin(d))
        if d[j] < distance * (1.0 - 1e-6):
            raise CaseError(
                f"{ind.label}: overlaps the ice at t = 0: the node at ({x[real][j]:.4g}, {y[real][j]:.4g}) m is "
                f"{d[j]:.3g} m from the body's surface (< 0: inside), closer than the contact distance "
                f"{distance:.3g} m; place the body at least that far from every node (a face on the plate's edge "
                "is dx/2 from the first nodes)")
    p = case.plate
    return ContactSetup(indenters=indenters, stiffness=k, stiffness_given=given, distance=distance,
                        mu=float(spec.mu) if spec is not None else 0.0, bond_stiffness=bond_k, approach_speed=v_a,
                        active=np.ascontiguousarray(real, dtype=np.uint8), x_first=float(x[0, 0]),
                        y_first=float(y[0, 0]), dx=dx, volume=lattice.volume, thickness=p.thickness,
                        density=density, self_contact=self_contact,
                        self_distance=(float(spec.self_distance) if self_contact and spec.self_distance is not None
                                       else SELF_DISTANCE_FACTOR * dx),
                        lattice=lattice if self_contact else None, bonds=bonds if self_contact else None)


def contact_info(setup: ContactSetup) -> dict:
    """For ``icepd info``: penalty, distance, friction, the indenters' widths."""
    return {"contact_stiffness": setup.stiffness, "contact_stiffness_default": not setup.stiffness_given,
            "contact_bond_stiffness": setup.bond_stiffness, "contact_distance": setup.distance, "contact_mu": setup.mu,
            "approach_speed": setup.approach_speed, "indenter_widths": [ind.width for ind in setup.indenters]}


class ContactForce:
    """Runtime contact of one solve: adds the forces, keeps the accumulators, reports history.

    Call :meth:`apply` once per force evaluation (time t, after the bond
    forces); it returns the indenters' work on the ice since the previous
    call (J).  As an observer (``obj(model, state)``) it gives the history
    entries.  Its whole state is :meth:`checkpoint_state` (numpy arrays and
    floats) and comes back with :meth:`restore_state`.
    """

    def __init__(self, setup: ContactSetup, shape: tuple[int, int]):
        self.setup = setup
        n = len(setup.indenters)
        self._rows = np.zeros((shape[0], ROW_FIELDS))
        self._circle = [np.array([ind.center[0], ind.center[1], ind.radius]) for ind in setup.indenters]
        self._verts = [np.array(ind.vertices if ind.kind != CIRCLE else np.zeros((1, 2)), order="C")  # a copy:
                       for ind in setup.indenters]                                               # moved each step
        self._normals = [np.ascontiguousarray(ind.edge_normals() if ind.kind != CIRCLE else np.zeros((1, 2)))
                         for ind in setup.indenters]
        self._tangent = [(-float(ind.direction[1]), float(ind.direction[0])) for ind in setup.indenters]
        # state (checkpoint_state)
        self.t_prev = 0.0
        self.started = 0.0  # 1.0 after the first apply
        self.s_prev = np.zeros((n, 2))
        self.f_prev = np.zeros((n, 2))        # contact force on the ice at the previous call (N)
        self.impulse = np.zeros((n, 2))       # time integral of the force on the ice (N s)
        self.work = np.zeros(n)               # work of each indenter on the ice (J)
        self.friction = 0.0                   # energy lost to friction (J)
        self.last = np.zeros((n, 8))          # last totals: fx, fy, count, energy, friction power, tmin, tmax, dmin
        self.min_distance = np.full(n, np.inf)  # smallest signed node distance seen (m)
        self.calls = 0                          # apply calls (the ice-ice candidates refresh by it)
        self.self_energy = 0.0                  # ice-ice contact energy at the last call (J)
        self.cand_iy = np.zeros(0, dtype=np.int64)  # ice-ice contact: nodes with a broken bond
        self.cand_ix = np.zeros(0, dtype=np.int64)
        if setup.self_contact:
            st = setup.lattice.stencil
            self._reach = int(max(np.abs(st.di).max(), np.abs(st.dj).max()))
            self._lut = np.full((2 * self._reach + 1, 2 * self._reach + 1), -1, dtype=np.int64)
            self._lut[st.dj + self._reach, st.di + self._reach] = np.arange(st.size)

    def apply(self, u: np.ndarray, v: np.ndarray, t: float, force: np.ndarray) -> float:
        """Add the contact force densities at time ``t`` (s) for displacements ``u`` and
        velocities ``v`` (2, NY, NX) to ``force`` (2, NY, NX, N/m^3); return the work (J)."""
        s = self.setup
        vol, dc = s.volume, s.distance
        dt = t - self.t_prev
        stick = s.density / dt if dt > 0 else math.inf  # friction stops, never reverses, sliding in a step
        work = 0.0
        for i, ind in enumerate(s.indenters):
            disp = ind.displacement(t)
            vb = ind.velocity_at(t)
            if ind.kind == CIRCLE:
                self._circle[i][0], self._circle[i][1] = ind.center[0] + disp[0], ind.center[1] + disp[1]
            else:
                np.add(ind.vertices, disp, out=self._verts[i])
            xmin, xmax, ymin, ymax = ind.bounds(t)
            box = np.array([xmin - dc, xmax + dc, ymin - dc, ymax + dc])
            tx, ty = self._tangent[i]
            out = contact_forces(u[0], u[1], v[0], v[1], s.active, s.x_first, s.y_first, s.dx, ind.kind,
                                 self._circle[i], self._verts[i], self._normals[i], box, dc, s.stiffness, s.mu,
                                 float(vb[0]), float(vb[1]), stick, tx, ty, force[0], force[1], self._rows)
            f = np.array([out[0] * vol, out[1] * vol])
            if not self.started:
                self.f_prev[i] = f
                self.s_prev[i] = disp
            work += 0.5 * float(np.dot(self.f_prev[i] + f, disp - self.s_prev[i]))
            self.work[i] += 0.5 * float(np.dot(self.f_prev[i] + f, disp - self.s_prev[i]))
            self.impulse[i] += 0.5 * (self.f_prev[i] + f) * dt
            self.friction += out[4] * vol * dt
            self.f_prev[i], self.s_prev[i] = f, disp
            self.last[i] = out
            self.min_distance[i] = min(self.min_distance[i], out[7])
        if s.self_contact:
            if self.calls % SELF_REFRESH == 0:
                self._refresh_candidates()
            self.self_energy = vol * self_contact_forces(
                u[0], u[1], self.cand_iy, self.cand_ix, s.x_first, s.y_first, s.dx, s.self_distance,
                s.stiffness / SELF_PAIRS, s.bonds.code, self._lut, self._reach, force[0], force[1])
        self.calls += 1
        self.t_prev = t
        self.started = 1.0
        return work

    def _refresh_candidates(self) -> None:
        """The real nodes with at least one broken bond: those that may touch unbonded ice."""
        from .kernels.bond_state import damage

        s = self.setup
        iy, ix = np.nonzero((damage(s.lattice, s.bonds) > 0.0) & (s.active != 0))
        self.cand_iy, self.cand_ix = iy.astype(np.int64), ix.astype(np.int64)

    def __call__(self, model, state) -> dict:
        """History entries (see README 'Ice against structures')."""
        s = self.setup
        row = {"contact_energy": float(self.last[:, 3].sum()) * s.volume + self.self_energy,
               "friction_dissipated": self.friction}
        if s.self_contact:
            row["self_contact_energy"] = self.self_energy
            row["self_contact_candidates"] = int(len(self.cand_iy))
        for i, ind in enumerate(s.indenters):
            key = f"indenter_{i}_"
            f = self.f_prev[i]
            count = self.last[i, 2]
            row[key + "force_x"] = -float(f[0])  # force the ice exerts on the body (N)
            row[key + "force_y"] = -float(f[1])
            row[key + "load"] = float(np.dot(f, ind.direction))  # N, > 0 when the ice resists the push
            row[key + "contact_nodes"] = int(count)
            row[key + "contact_width"] = float(self.last[i, 6] - self.last[i, 5] + s.dx) if count > 0 else 0.0
            row[key + "impulse_x"], row[key + "impulse_y"] = float(self.impulse[i, 0]), float(self.impulse[i, 1])
            row[key + "work"] = float(self.work[i])
            row[key + "min_distance"] = float(self.min_distance[i])
        return row

    def checkpoint_state(self) -> dict:
        return {"t_prev": self.t_prev, "started": self.started, "s_prev": self.s_prev.copy(),
                "f_prev": self.f_prev.copy(), "impulse": self.impulse.copy(), "work": self.work.copy(),
                "friction": self.friction, "last": self.last.copy(), "min_distance": self.min_distance.copy(),
                "calls": self.calls, "self_energy": self.self_energy, "cand_iy": self.cand_iy.copy(),
                "cand_ix": self.cand_ix.copy()}

    def restore_state(self, d: dict) -> None:
        self.t_prev, self.started, self.friction = float(d["t_prev"]), float(d["started"]), float(d["friction"])
        for name in ("s_prev", "f_prev", "impulse", "work", "last", "min_distance"):
            getattr(self, name)[...] = np.asarray(d[name])
        self.calls, self.self_energy = int(d["calls"]), float(d["self_energy"])
        self.cand_iy = np.asarray(d["cand_iy"], dtype=np.int64)
        self.cand_ix = np.asarray(d["cand_ix"], dtype=np.int64)


# --------------------------------------------------------------------------- measures


def contact_measures(setup: ContactSetup, history: dict, dt: float, history_every: int) -> dict:
    """Summary measures of each indenter's load history.

    ``peak_force`` and ``mean_force`` (N) of the load (the contact force along
    the body's direction) over the window from the first history step with a
    node in contact to the end of the run (``mean`` as the time average);
    ``global_pressure`` = peak / (w h) and ``mean_pressure`` = mean / (w h) (Pa,
    w the body's width, h the plate thickness); ``dominant_frequency`` (Hz): the
    peak of the amplitude spectrum (NumPy FFT, mean removed) of the load over
    the window's regularly spaced history samples (None with fewer than 8);
    ``max_penetration`` (m): the deepest any node went inside the body over
    every step (0 if none); ``first_contact_time`` (s).  The first indenter's
    measures are also top-level keys.
    """
    if not setup.indenters:
        return {}
    t = np.asarray(history["time"], dtype=float)
    steps = np.asarray(history["step"])
    per = []
    for i, ind in enumerate(setup.indenters):
        key = f"indenter_{i}_"
        load = np.asarray(history[key + "load"], dtype=float)
        nodes = np.asarray(history[key + "contact_nodes"])
        rec = {"indenter": i, "width": ind.width, "mean_force_window": "first contact to the end of the run",
               "max_penetration": max(0.0, -float(history[key + "min_distance"][-1])),
               "impulse_x": float(history[key + "impulse_x"][-1]), "impulse_y": float(history[key + "impulse_y"][-1])}
        touched = np.flatnonzero(nodes > 0)
        if len(touched) == 0:
            rec.update(first_contact_time=None, peak_force=0.0, mean_force=0.0, global_pressure=0.0,
                       mean_pressure=0.0, dominant_frequency=None)
        else:
            a = int(touched[0])
            tw, lw = t[a:], load[a:]
            mean = float(np.trapezoid(lw, tw) / (tw[-1] - tw[0])) if tw[-1] > tw[0] else float(lw[0])
            area = ind.width * setup.thickness
            rec.update(first_contact_time=float(t[a]), peak_force=float(lw.max()), mean_force=mean,
                       global_pressure=float(lw.max()) / area, mean_pressure=mean / area,
                       dominant_frequency=dominant_frequency(lw[steps[a:] % history_every == 0], dt * history_every))
        per.append(rec)
    out = {k: per[0][k] for k in ("peak_force", "mean_force", "global_pressure", "mean_pressure", "dominant_frequency",
                                  "first_contact_time", "max_penetration")}
    out["indenter_width"] = per[0]["width"]
    out["indenters"] = per
    return out


def dominant_frequency(signal: np.ndarray, spacing: float) -> float | None:
    """Frequency (Hz) of the largest non-zero peak of the amplitude spectrum of ``signal``
    sampled every ``spacing`` s (mean removed); None with fewer than 8 samples."""
    signal = np.asarray(signal, dtype=float)
    if len(signal) < 8:
        return None
    amp = np.abs(np.fft.rfft(signal - signal.mean()))
    freq = np.fft.rfftfreq(len(signal), d=spacing)
    return float(freq[1 + int(np.argmax(amp[1:]))])
