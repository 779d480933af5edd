"""Penalty contact of grid nodes with one rigid body (a circle or a simple polygon).

A node at current position p = x + u, at signed distance d from the body
(> 0 outside) with outward normal n, closer than the contact distance d_c,
gets the force density (N/m^3)

    f = k (d_c - d) n  -  min(mu k (d_c - d), stick |w|) w / |w|

with k the penalty (N/m^4) and w the tangential part of its velocity relative
to the body: Coulomb friction (mu = 0: frictionless), never more than the
force density ``stick |w|`` (stick = rho / dt) that stops the sliding within
one step, so that an explicit step cannot reverse it (sticking).  The
contact potential density is k (d_c - d)^2 / 2.  Arrays are (NY, NX); node
coordinates are ``x_first + ix dx``, ``y_first + iy dx`` plus u.  Nodes
outside the body's bounding box widened by d_c (``box``) are skipped: a
branch-free first pass over each row finds whether any of its nodes is in
the box, and only such rows run the full loop; ``active`` (uint8) marks the
nodes that take part.  Rows are summed in row order.  The rigid-body kernel
runs on one thread: the scan costs 0.15 ms at N = 400, less than waking the
thread pool for a second parallel region per step would (it measured
0.22-0.29 ms parallel, 0.39 ms before the first pass).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: columns of the per-row work array ``rows`` (NY, ROW_FIELDS): sums of fx, fy, count,
#: energy, friction power; min and max of p . t; min signed distance
ROW_FIELDS = 8


@njit(inline="always", boundscheck=False)
def circle_distance(px, py, cx, cy, r):
    """Signed distance (m) of (px, py) to the circle and the outward normal."""
    ex = px - cx
    ey = py - cy
    rr = math.sqrt(ex * ex + ey * ey)
    if rr > 0.0:
        return rr - r, ex / rr, ey / rr
    return -r, 1.0, 0.0


@njit(inline="always", boundscheck=False)
def polygon_distance(px, py, verts, normals):
    """Signed distance (m) of (px, py) to the polygon ``verts`` (M, 2) (counter-clockwise,
    edge ``e`` from vertex e to e + 1, outward unit normals ``normals`` (M, 2)) and the
    outward normal: from the closest surface point, or the edge's normal on the surface."""
    m = verts.shape[0]
    best = math.inf
    qx = 0.0
    qy = 0.0
    edge = 0
    inside = False
    for e in range(m):
        ax = verts[e, 0]
        ay = verts[e, 1]
        f = e + 1 if e + 1 < m else 0
        bx = verts[f, 0]
        by = verts[f, 1]
        ex = bx - ax
        ey = by - ay
        t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
        t = min(1.0, max(0.0, t))
        cx = ax + t * ex
        cy = ay + t * ey
        d2 = (px - cx) * (px - cx) + (py - cy) * (py - cy)
        if d2 < best:
            best = d2
            qx = cx
            qy = cy
            edge = e
        if (ay > py) != (by > py):
            if px < ax + (py - ay) * ex / ey:
                inside = not inside
    d = math.sqrt(best)
    if d > 0.0:
        s = -1.0 if inside else 1.0
        return s * d, s * (px - qx) / d, s * (py - qy) / d
    return 0.0, normals[edge, 0], normals[edge, 1]


@njit(parallel=False, cache=True, boundscheck=False)
def contact_forces(ux, uy, vx, vy, active, x_first, y_first, dx, kind, circle, verts, normals, box, distance,
                   stiffness, mu, body_vx, body_vy, stick, tx, ty, fx, fy, rows):
    """Add the contact force densities of one body to ``fx, fy`` (NY, NX); return totals.

    ``kind`` 0: circle ``circle = (cx, cy, r)``; 1: polygon ``verts``,
    ``normals`` (M, 2), both at the body's current position.  ``box`` =
    (xmin, xmax, ymin, ymax) of the body widened by ``distance``.
    ``(body_vx, body_vy)`` is the body's velocity (friction), ``(tx, ty)`` the
    unit vector along which the contact width is measured.

    Returns (sum fx, sum fy (N/m^3, times the node volume: N), nodes in
    contact, sum of k g^2 / 2 (times volume: J), friction power density sum
    (times volume: W), min and max of p . t over the nodes in contact (m; inf
    and -inf without contact), the smallest signed distance of a node in
    the box (m; inf when none)).
    """
    ny, nx = ux.shape
    for iy in prange(ny):
        y_ref = y_first + iy * dx
        sfx = 0.0
        sfy = 0.0
        count = 0.0
        energy = 0.0
        friction = 0.0
        tmin = math.inf
        tmax = -math.inf
        dmin = math.inf
        # a branch-free (vectorised) first pass: does any node of this row lie in the box?
        # Most rows have none and skip the full loop (same results: they add nothing;
        # a node at a NaN position, i.e. a run that has blown up, counts as outside).
        hits = 0
        for ix in range(nx):
            px = x_first + ix * dx + ux[iy, ix]
            py = y_ref + uy[iy, ix]
            hits += (px >= box[0]) & (px <= box[1]) & (py >= box[2]) & (py <= box[3])
        for ix in range(nx if hits > 0 else 0):
            px = x_first + ix * dx + ux[iy, ix]
            py = y_ref + uy[iy, ix]
            if px < box[0] or px > box[1] or py < box[2] or py > box[3] or active[iy, ix] == 0:
                continue
            if kind == 0:
                d, nxn, nyn = circle_distance(px, py, circle[0], circle[1], circle[2])
            else:
                d, nxn, nyn = polygon_distance(px, py, verts, normals)
            dmin = min(dmin, d)
            g = distance - d
            if g <= 0.0:
                continue
            fn = stiffness * g
            gx = fn * nxn
            gy = fn * nyn
            if mu > 0.0:
                rvx = vx[iy, ix] - body_vx
                rvy = vy[iy, ix] - body_vy
                vn = rvx * nxn + rvy * nyn
                wx = rvx - vn * nxn
                wy = rvy - vn * nyn
                w = math.sqrt(wx * wx + wy * wy)
                if w > 0.0:
                    ft = min(mu * fn, stick * w)
                    gx -= ft * wx / w
                    gy -= ft * wy / w
                    friction += ft * w
            fx[iy, ix] += gx
            fy[iy, ix] += gy
            sfx += gx
            sfy += gy
            count += 1.0
            energy += 0.5 * stiffness * g * g
            s = px * tx + py * ty
            tmin = min(tmin, s)
            tmax = max(tmax, s)
        rows[iy, 0] = sfx
        rows[iy, 1] = sfy
        rows[iy, 2] = count
        rows[iy, 3] = energy
        rows[iy, 4] = friction
        rows[iy, 5] = tmin
        rows[iy, 6] = tmax
        rows[iy, 7] = dmin
    sfx = 0.0
    sfy = 0.0
    count = 0.0
    energy = 0.0
    friction = 0.0
    tmin = math.inf
    tmax = -math.inf
    dmin = math.inf
    for iy in range(ny):
        sfx += rows[iy, 0]
        sfy += rows[iy, 1]
        count += rows[iy, 2]
        energy += rows[iy, 3]
        friction += rows[iy, 4]
        tmin = min(tmin, rows[iy, 5])
        tmax = max(tmax, rows[iy, 6])
        dmin = min(dmin, rows[iy, 7])
    return sfx, sfy, count, energy, friction, tmin, tmax, dmin


@njit(cache=True, boundscheck=False)
def _cell_sort(px, py, h, xmin, ymin, ncx, ncy, cell, start, items):
    """Counting sort of the points into square cells of side ``h``: the points of cell c are
    ``items[start[c]:start[c + 1]]``; ``cell`` (M,) gets each point's cell."""
    m = px.shape[0]
    for c in range(ncx * ncy + 1):
        start[c] = 0
    for i in range(m):
        cx = min(ncx - 1, int((px[i] - xmin) / h))
        cy = min(ncy - 1, int((py[i] - ymin) / h))
        cell[i] = cy * ncx + cx
        start[cell[i] + 1] += 1
    for c in range(ncx * ncy):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(m):
        items[fill[cell[i]]] = i
        fill[cell[i]] += 1


@njit(parallel=True, cache=True, boundscheck=False)
def _self_pairs(px, py, iy_of, ix_of, cell, start, items, ncx, ncy, rc, k, code, lut, reach, fx, fy, energy):
    m = px.shape[0]
    for i in prange(m):
        ci = cell[i]
        cx = ci % ncx
        cy = ci // ncx
        gx = 0.0
        gy = 0.0
        e = 0.0
        for ny_ in range(max(0, cy - 1), min(ncy, cy + 2)):
            for nx_ in range(max(0, cx - 1), min(ncx, cx + 2)):
                c = ny_ * ncx + nx_
                for q in range(start[c], start[c + 1]):
                    j = items[q]
                    if j == i:
                        continue
                    ex = px[i] - px[j]
                    ey = py[i] - py[j]
                    d2 = ex * ex + ey * ey
                    if d2 >= rc * rc:
                        continue
                    di = ix_of[j] - ix_of[i]
                    dj = iy_of[j] - iy_of[i]
                    if abs(di) <= reach and abs(dj) <= reach:
                        s = lut[dj + reach, di + reach]
                        if s >= 0 and code[s, iy_of[i], ix_of[i]] != 0:
                            continue  # still bonded: the bond carries this pair
                    d = math.sqrt(d2)
                    g = rc - d
                    if d > 0.0:
                        gx += k * g * ex / d
                        gy += k * g * ey / d
                    e += 0.25 * k * g * g  # half of the pair's k g^2 / 2 on each side
        fx[iy_of[i], ix_of[i]] += gx
        fy[iy_of[i], ix_of[i]] += gy
        energy[i] = e


@njit(cache=True, boundscheck=False)
def self_contact_forces(ux, uy, iy_of, ix_of, x_first, y_first, dx, rc, k, code, lut, reach, fx, fy):
    """Ice-ice contact: the nodes ``(iy_of, ix_of)`` (M,) (those with a broken bond) repel
    each other when closer than ``rc`` and not bonded: force density ``k (rc - d)`` along the
    line between them, on both.  Neighbours come from a cell list (cells of side rc) on the
    current positions.  ``lut`` ((2 reach + 1)^2) maps a grid offset (dj, di) to its stencil
    index (or -1); a pair is bonded when ``code[s, iy, ix] != 0``.  Adds to ``fx, fy``;
    returns the contact energy density sum (times the node volume: J)."""
    m = iy_of.shape[0]
    if m < 2:
        return 0.0
    px = np.empty(m)
    py = np.empty(m)
    for i in range(m):
        px[i] = x_first + ix_of[i] * dx + ux[iy_of[i], ix_of[i]]
        py[i] = y_first + iy_of[i] * dx + uy[iy_of[i], ix_of[i]]
    xmin = px.min()
    ymin = py.min()
    ncx = max(1, min(4096, int((px.max() - xmin) / rc) + 1))
    ncy = max(1, min(4096, int((py.max() - ymin) / rc) + 1))
    h = max(rc, (px.max() - xmin) / ncx * (1.0 + 1e-12), (py.max() - ymin) / ncy * (1.0 + 1e-12))
    cell = np.empty(m, dtype=np.int64)
    start = np.empty(ncx * ncy + 1, dtype=np.int64)
    items = np.empty(m, dtype=np.int64)
    _cell_sort(px, py, h, xmin, ymin, ncx, ncy, cell, start, items)
    energy = np.empty(m)
    _self_pairs(px, py, iy_of, ix_of, cell, start, items, ncx, ncy, rc, k, code, lut, reach, fx, fy, energy)
    total = 0.0
    for i in range(m):
        total += energy[i]
    return total
