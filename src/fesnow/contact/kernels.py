"""Contact kernels, the common part (pure numba functions over arrays; orchestration lives in ``pair.py``):
the projection on a face, the penalty stiffness, the normal and friction response and the per-chunk
bookkeeping. The kernels: ``node_face.py`` (faces), ``node_shape.py`` (analytic shapes), the search in
``search.py``.


Node-to-surface penalty contact with Coulomb-type friction, for one slave node list against either a
list of bilinear master faces or an analytic rigid shape. Per slave node s at t^n (positions x^n,
velocities v^(n-1/2), step dt^(n-1/2) = dt_prev, coming step dt):

* closest point x_c of x_s on a candidate face (Gauss-Newton on the bilinear patch x(xi, eta), warm
  started at the previous projection), normal n = x_xi x x_eta / |.|, gap g = (x_s - x_c).n - o_m - o_s
  with the contact offsets of the master face and of the slave node (a shell's distance from its nodes to
  the face it touches with; 0 for solids);
  the face with the smallest |g| among those whose projection lies inside (|xi|, |eta| <= 1 + tol),
  whose normal opposes the slave node's area vector a_s (the sum of a quarter of its surface faces'
  area vectors: n . a_s < -0.1 |a_s|, so that a node on an edge does not catch the side face of the
  master it lies in) and with -g below the depth limit wins; a node with g >= 0 is open. The node's
  contact area is A_s = -n . a_s, its tributary area projected on the master (an edge node counts
  only the faces that face the master);
* penalty stiffness by the pair's rule: ``element`` k = f_el A_s min(K_s/d_s, K_m/d_m) (K A^2/V written per
  unit area, d = V/A the element depth under the face; on the slave side the face around the node that
  best opposes the normal; A_s the node's contact area),
  ``soft`` k = f_soft m*/dt^2 (LS-DYNA SOFT=1) with the effective mass
  m* = 1/(1/m_s + sum_a N_a^2/m_a) (a rigid or prescribed node has 1/m = 0), ``max`` the larger of the
  two, ``constant`` k = eps A_s; then capped at cap m*/dt^2 so that the contact spring never cuts the
  stable time step (a node on a spring k beside its elements stays stable while k dt^2/m* <= 4 -
  (omega_el dt)^2, and omega_el dt <= 2 x safety);
* normal force f_n = max(0, k (-g) - c v_n), c = zeta 2 sqrt(k m*) the optional contact damping;
* friction: the tangential force of the last step, projected on the new tangent plane, minus
  k_t dt_prev v_t (v_t the tangential relative velocity) is the trial force; beyond mu(v, p) f_n it is
  scaled back and the excess over k_t is the slip increment, dissipating mu f_n dslip;
* the slave gets f = f_n n + f_t, master node a gets -N_a f (the analytic body gets -f at x_c);
* a sudden penetration, deeper by more than P_SUDDEN element depths than the node's last step (no
  approach does that in a step: the node came in through an edge, or erosion exposed the face), is
  tracked, not resisted (LS-DYNA's IGNORE = 1): that depth is the node's reference depth d_r, the
  force acts on -g - d_r only, and d_r shrinks to -g whenever the node comes out (``_tracked_gap``;
  docs/contact.md, "Sudden penetration").

Energy: the contact forces go into f_ext, and the nodal kernel books their work into W_ext. Each
kernel returns the same trapezoid work, 1/2 dt_prev (f^(n-1) + f^n) . (v_s - v_m)^(n-1/2), summed
over the slave nodes with last step's and this step's faces and weights, so that the caller can move
it from W_ext to E_contact (see ``pair.py``).

Every parallel loop runs over a fixed number of chunks set by the slave count, writes per-node rows
and one row of ``out`` per chunk; the scatter into the nodes is a separate serial loop. Results are
bitwise the same for any thread count.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .friction import friction_mu

# penalty rules
RULE_ELEMENT, RULE_SOFT, RULE_MAX, RULE_CONSTANT = 0, 1, 2, 3
RULES = {"element": RULE_ELEMENT, "soft": RULE_SOFT, "max": RULE_MAX, "constant": RULE_CONSTANT}
# parameter vector
(P_RULE, P_FEL, P_FSOFT, P_CAP, P_EPS, P_KT, P_DAMP, P_DEPTH, P_DT, P_DTPREV, P_TOL, P_MORTAR, P_SKIPPREV, P_EDGES,
 P_SUDDEN) = range(15)
NPAR = 15
# per-chunk output columns
(O_FNX, O_FNY, O_FNZ, O_FTX, O_FTY, O_FTZ, O_DFRIC, O_EN, O_ET, O_DVISC, O_PENR, O_PEN, O_NACT, O_SUMK,
 O_WORK, O_FN, O_KMIN, O_KMAX, O_BFX, O_BFY, O_BFZ, O_BMX, O_BMY, O_BMZ, O_DMAX, O_TRACK, O_NTRACK) = range(27)
OUT_W = 27
# status
OPEN, STICK, SLIP = 0, 1, 2
# project_quad's defaults as typed values for the callers inside kernels: an omitted argument or an int
# literal is a type signature of its own (a second compile of project_quad), np.int64 is the int64 of the
# callers that pass their own iteration count
NO_REJECT = 1e300
MAXIT = np.int64(6)


@njit(cache=True, inline="always")
def _node_winv(n, mass, bc_map):
    m = mass[n]
    if m <= 0.0 or (bc_map[n, 0] >= 0 and bc_map[n, 1] >= 0 and bc_map[n, 2] >= 0):
        return 0.0
    return 1.0 / m


@njit(cache=True, inline="always")
def offset_edge_gap(xq, xi, eta, p0, p1, p2, cx, cy, cz, nx, ny, nz, off, tol):
    """Gap of a node to the rounded edge of an offset face (docs/contact.md, "Offset edges").

    A face with the contact offset o = o_m + o_s stands for the surface at distance o from it; beyond
    the face's boundary that surface is a quarter cylinder of radius o about the edge (the Minkowski sum
    of the face with a ball of radius o). A node that projects outside the face (|xi| or |eta| > 1 + tol)
    but within the reach o / h of the edge (h the half length of the face along that coordinate; at
    most half a face), on the outer side of the face's plane at the clamped point c, has the gap
    g = |x - c| - o along the normal n = (x - c)/|x - c|. Returns (g, n); g = 1e300 where the edge
    does not apply."""
    hx = 0.25 * np.sqrt((xq[1, 0] - xq[0, 0] + xq[2, 0] - xq[3, 0]) ** 2 + (xq[1, 1] - xq[0, 1] + xq[2, 1] - xq[3, 1]) ** 2
                        + (xq[1, 2] - xq[0, 2] + xq[2, 2] - xq[3, 2]) ** 2)
    he = 0.25 * np.sqrt((xq[3, 0] - xq[0, 0] + xq[2, 0] - xq[1, 0]) ** 2 + (xq[3, 1] - xq[0, 1] + xq[2, 1] - xq[1, 1]) ** 2
                        + (xq[3, 2] - xq[0, 2] + xq[2, 2] - xq[1, 2]) ** 2)
    if not (hx > 0.0 and he > 0.0) or abs(xi) > 1.0 + tol + off / hx or abs(eta) > 1.0 + tol + off / he \
            or abs(xi) >= 1.5 or abs(eta) >= 1.5:  # (project_quad gives up beyond 1.5: half a face's reach)
        return 1e300, nx, ny, nz
    d0 = p0 - cx
    d1 = p1 - cy
    d2 = p2 - cz
    if d0 * nx + d1 * ny + d2 * nz <= 0.0:
        return 1e300, nx, ny, nz
    dl = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return dl - off, d0 / dl, d1 / dl, d2 / dl


@njit(cache=True)
def project_quad(xq, p0, p1, p2, xi, eta, reject=1e300, maxit=6):
    """Closest point of (p0, p1, p2) on the bilinear quad with corner coordinates xq (4, 3).

    Returns (xi, eta, cx, cy, cz, nx, ny, nz): the (unclamped) natural coordinates, the point and
    the unit normal x_xi x x_eta at the (clamped) point. With ``reject``, an iterate beyond
    |xi|, |eta| > reject stops the iteration early (the caller discards points outside the face).
    An affine face (a flat parallelogram) converges in one step: pass maxit=1."""
    for it in range(maxit):
        xa = xi
        ea = eta
        if xa > 1.5:
            xa = 1.5
        elif xa < -1.5:
            xa = -1.5
        if ea > 1.5:
            ea = 1.5
        elif ea < -1.5:
            ea = -1.5
        n0 = 0.25 * (1.0 - xa) * (1.0 - ea)
        n1 = 0.25 * (1.0 + xa) * (1.0 - ea)
        n2 = 0.25 * (1.0 + xa) * (1.0 + ea)
        n3 = 0.25 * (1.0 - xa) * (1.0 + ea)
        r0 = n0 * xq[0, 0] + n1 * xq[1, 0] + n2 * xq[2, 0] + n3 * xq[3, 0] - p0
        r1 = n0 * xq[0, 1] + n1 * xq[1, 1] + n2 * xq[2, 1] + n3 * xq[3, 1] - p1
        r2 = n0 * xq[0, 2] + n1 * xq[1, 2] + n2 * xq[2, 2] + n3 * xq[3, 2] - p2
        a0 = 0.25 * ((1.0 - ea) * (xq[1, 0] - xq[0, 0]) + (1.0 + ea) * (xq[2, 0] - xq[3, 0]))
        a1 = 0.25 * ((1.0 - ea) * (xq[1, 1] - xq[0, 1]) + (1.0 + ea) * (xq[2, 1] - xq[3, 1]))
        a2 = 0.25 * ((1.0 - ea) * (xq[1, 2] - xq[0, 2]) + (1.0 + ea) * (xq[2, 2] - xq[3, 2]))
        b0 = 0.25 * ((1.0 - xa) * (xq[3, 0] - xq[0, 0]) + (1.0 + xa) * (xq[2, 0] - xq[1, 0]))
        b1 = 0.25 * ((1.0 - xa) * (xq[3, 1] - xq[0, 1]) + (1.0 + xa) * (xq[2, 1] - xq[1, 1]))
        b2 = 0.25 * ((1.0 - xa) * (xq[3, 2] - xq[0, 2]) + (1.0 + xa) * (xq[2, 2] - xq[1, 2]))
        g1 = a0 * r0 + a1 * r1 + a2 * r2
        g2 = b0 * r0 + b1 * r1 + b2 * r2
        a11 = a0 * a0 + a1 * a1 + a2 * a2
        a12 = a0 * b0 + a1 * b1 + a2 * b2
        a22 = b0 * b0 + b1 * b1 + b2 * b2
        det = a11 * a22 - a12 * a12
        if not (det > 0.0):
            break
        dxi = -(a22 * g1 - a12 * g2) / det
        deta = -(a11 * g2 - a12 * g1) / det
        xi = xa + dxi
        eta = ea + deta
        if abs(xi) > reject or abs(eta) > reject:
            return xi, eta, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0  # clearly outside: no point, no normal
        if abs(dxi) + abs(deta) < 1e-12:
            break
    xc = min(1.0, max(-1.0, xi))
    ec = min(1.0, max(-1.0, eta))
    n0 = 0.25 * (1.0 - xc) * (1.0 - ec)
    n1 = 0.25 * (1.0 + xc) * (1.0 - ec)
    n2 = 0.25 * (1.0 + xc) * (1.0 + ec)
    n3 = 0.25 * (1.0 - xc) * (1.0 + ec)
    cx = n0 * xq[0, 0] + n1 * xq[1, 0] + n2 * xq[2, 0] + n3 * xq[3, 0]
    cy = n0 * xq[0, 1] + n1 * xq[1, 1] + n2 * xq[2, 1] + n3 * xq[3, 1]
    cz = n0 * xq[0, 2] + n1 * xq[1, 2] + n2 * xq[2, 2] + n3 * xq[3, 2]
    a0 = 0.25 * ((1.0 - ec) * (xq[1, 0] - xq[0, 0]) + (1.0 + ec) * (xq[2, 0] - xq[3, 0]))
    a1 = 0.25 * ((1.0 - ec) * (xq[1, 1] - xq[0, 1]) + (1.0 + ec) * (xq[2, 1] - xq[3, 1]))
    a2 = 0.25 * ((1.0 - ec) * (xq[1, 2] - xq[0, 2]) + (1.0 + ec) * (xq[2, 2] - xq[3, 2]))
    b0 = 0.25 * ((1.0 - xc) * (xq[3, 0] - xq[0, 0]) + (1.0 + xc) * (xq[2, 0] - xq[1, 0]))
    b1 = 0.25 * ((1.0 - xc) * (xq[3, 1] - xq[0, 1]) + (1.0 + xc) * (xq[2, 1] - xq[1, 1]))
    b2 = 0.25 * ((1.0 - xc) * (xq[3, 2] - xq[0, 2]) + (1.0 + xc) * (xq[2, 2] - xq[1, 2]))
    nx = a1 * b2 - a2 * b1
    ny = a2 * b0 - a0 * b2
    nz = a0 * b1 - a1 * b0
    nl = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nl > 0.0:
        nx /= nl
        ny /= nl
        nz /= nl
    return xi, eta, cx, cy, cz, nx, ny, nz


@njit(cache=True, inline="always")
def _stiffness(par, kel_s, kel_m, area, mstar, kfz, s):
    """Penalty stiffness of slave s: computed by the rule when the node comes into contact and then
    kept for the whole contact episode (kfz[s]), so that a spring never stiffens while it is loaded
    (which would create energy); only the stability cap may lower it. The soft rule and the cap use the
    larger of this and the last step (a sliver step at a stage's end made k ~ m/dt^2 explode)."""
    rule = int(par[P_RULE])
    dt = max(par[P_DT], par[P_DTPREV])  # the step's scale: a stage's short last step must not stiffen it
    finite = mstar < 1e300
    if kfz[s] > 0.0:
        k = kfz[s]
        if finite and dt > 0.0:
            kc = par[P_CAP] * mstar / (dt * dt)
            if k > kc:
                k = kc
        kfz[s] = k
        return k
    ke = 0.0  # per unit area: K / depth of the softer side
    if kel_s > 0.0 and kel_m > 0.0:
        ke = min(kel_s, kel_m)
    elif kel_s > 0.0:
        ke = kel_s
    elif kel_m > 0.0:
        ke = kel_m
    ke *= par[P_FEL] * area
    ks = par[P_FSOFT] * mstar / (dt * dt) if finite and dt > 0.0 else 0.0
    if rule == RULE_ELEMENT:
        k = ke
    elif rule == RULE_SOFT:
        k = ks
    elif rule == RULE_MAX:
        k = max(ke, ks)
    else:
        k = par[P_EPS] * area
    if finite and dt > 0.0:
        kc = par[P_CAP] * mstar / (dt * dt)
        if k > kc:
            k = kc
    kfz[s] = k
    return k


@njit(cache=True, inline="always")
def _slave_kel(s, nx, ny, nz, nptr, nidx, fnorm, fkel):
    """K/d of the slave face around node s that best opposes the contact normal n (d its element depth)."""
    best = -2.0
    k = 0.0
    for j in range(nptr[s], nptr[s + 1]):
        f = nidx[j]
        d = -(fnorm[f, 0] * nx + fnorm[f, 1] * ny + fnorm[f, 2] * nz)
        if d > best:
            best = d
            k = fkel[f]
    return k


@njit(cache=True, inline="always")
def _respond(s, pen, nx, ny, nz, vrx, vry, vrz, k, mstar, area, par, law_id, fp, ft, slip):
    """Normal and tangential response of slave s; updates ft[s], slip[s]. Returns
    (fn, fx, fy, fz, dD, dvisc, status)."""
    dtp = par[P_DTPREV]
    vn = vrx * nx + vry * ny + vrz * nz
    c = 0.0
    if par[P_DAMP] > 0.0:
        mm = mstar if mstar < 1e300 else 0.0
        c = par[P_DAMP] * 2.0 * np.sqrt(k * mm)
    fn = k * pen - c * vn
    if fn < 0.0:
        fn = 0.0
    dvisc = c * vn * vn * dtp if fn > 0.0 else 0.0
    # tangential
    vtx = vrx - vn * nx
    vty = vry - vn * ny
    vtz = vrz - vn * nz
    fox = ft[s, 0]
    foy = ft[s, 1]
    foz = ft[s, 2]
    mo = np.sqrt(fox * fox + foy * foy + foz * foz)
    fo_n = fox * nx + foy * ny + foz * nz
    fox -= fo_n * nx
    foy -= fo_n * ny
    foz -= fo_n * nz
    mp = np.sqrt(fox * fox + foy * foy + foz * foz)
    if mp > 0.0:
        r = mo / mp
        fox *= r
        foy *= r
        foz *= r
    kt = par[P_KT] * k
    tx = fox - kt * vtx * dtp
    ty = foy - kt * vty * dtp
    tz = foz - kt * vtz * dtp
    tm = np.sqrt(tx * tx + ty * ty + tz * tz)
    vs = np.sqrt(vtx * vtx + vty * vty + vtz * vtz)
    mu = friction_mu(law_id, fp, vs, fn / area if area > 0.0 else 0.0)
    lim = mu * fn
    dD = 0.0
    status = STICK
    if tm > lim:
        status = SLIP
        if tm > 0.0:
            sc = lim / tm
            dsl = (tm - lim) / kt if kt > 0.0 else 0.0
            dD = lim * dsl
            slip[s] += dsl
            tx *= sc
            ty *= sc
            tz *= sc
    ft[s, 0] = tx
    ft[s, 1] = ty
    ft[s, 2] = tz
    return fn, fn * nx + tx, fn * ny + ty, fn * nz + tz, dD, dvisc, status


@njit(cache=True, inline="always")
def _open_node(s, b, kfz, ft, fs, fn_out, status_out):
    """A slave node out of contact this step: no force, the friction memory cleared."""
    kfz[s] = 0.0
    ft[s, 0] = 0.0
    ft[s, 1] = 0.0
    ft[s, 2] = 0.0
    fs[b, s, 0] = 0.0
    fs[b, s, 1] = 0.0
    fs[b, s, 2] = 0.0
    fn_out[s] = 0.0
    status_out[s] = OPEN


@njit(cache=True, inline="always")
def _book(acc, s, b, fn, fx, fy, fz, st, nx, ny, nz, vr0, vr1, vr2, dD, dvisc, k, pen, par, ft, s_h, fs, fn_out,
          status_out, dtp):
    """Store a slave node's contact force and add its work, forces, dissipation, energies and penalty
    statistics to the chunk's row ``acc`` (the same for face and shape masters)."""
    fs[b, s, 0] = fx
    fs[b, s, 1] = fy
    fs[b, s, 2] = fz
    fn_out[s] = fn
    status_out[s] = st
    acc[O_WORK] += 0.5 * dtp * (fx * vr0 + fy * vr1 + fz * vr2)
    acc[O_FNX] += fn * nx
    acc[O_FNY] += fn * ny
    acc[O_FNZ] += fn * nz
    acc[O_FTX] += fx - fn * nx
    acc[O_FTY] += fy - fn * ny
    acc[O_FTZ] += fz - fn * nz
    acc[O_FN] += fn
    acc[O_DFRIC] += dD
    acc[O_DVISC] += dvisc
    acc[O_EN] += 0.5 * k * pen * pen
    kt = par[P_KT] * k
    if kt > 0.0:
        acc[O_ET] += 0.5 * (ft[s, 0] ** 2 + ft[s, 1] ** 2 + ft[s, 2] ** 2) / kt
    r = pen / s_h[s] if s_h[s] > 0.0 else 0.0
    if r > acc[O_PENR]:
        acc[O_PENR] = r
    if pen > acc[O_PEN]:
        acc[O_PEN] = pen
    acc[O_NACT] += 1.0
    acc[O_SUMK] += k
    if k < acc[O_KMIN]:
        acc[O_KMIN] = k
    if k > acc[O_KMAX]:
        acc[O_KMAX] = k


@njit(cache=True, inline="always")
def _tracked_gap(acc, s, g, g_prev, depth, par, track):
    """The gap the penalty acts on, less the tracked penetration d_r = track[s] (LS-DYNA IGNORE = 1): a
    penetration -g deeper than last step's (g_prev; 1e300: none) by more than P_SUDDEN x depth sets
    d_r = -g; then g + d_r, with d_r lowered to -g as the node comes out (and to 0 once it is out).
    The deepest d_r in force goes to O_TRACK, the count of nodes with one to O_NTRACK."""
    pen_prev = -g_prev if g_prev < 0.0 else 0.0
    if -g - pen_prev > par[P_SUDDEN] * depth and -g > track[s]:
        track[s] = -g
    d = track[s]
    if d <= 0.0:
        return g
    if g >= 0.0:
        track[s] = 0.0
        return g
    if -g < d:
        d = -g
        track[s] = d
    if d > acc[O_TRACK]:
        acc[O_TRACK] = d
    acc[O_NTRACK] += 1.0
    return g + d


@njit(cache=True, inline="always")
def _contact_node(acc, s, b, n, pen, nx, ny, nz, kel_m, area, mstar, vm0, vm1, vm2, v, par, law_id, fp, ft, slip,
                  kfz, nptr, nidx, fnorm, fkel, s_h, fs, fn_out, status_out, dtp):
    """A slave node in contact (penetration pen along the normal n, the master moving with vm): penalty
    stiffness, normal and friction response, stored and booked (``_book``). Returns the force on the node."""
    k = _stiffness(par, _slave_kel(s, nx, ny, nz, nptr, nidx, fnorm, fkel), kel_m, area, mstar, kfz, s)
    vr0 = v[n, 0] - vm0
    vr1 = v[n, 1] - vm1
    vr2 = v[n, 2] - vm2
    fn, fx, fy, fz, dD, dvisc, st = _respond(s, pen, nx, ny, nz, vr0, vr1, vr2, k, mstar, area, par, law_id, fp,
                                             ft, slip)
    _book(acc, s, b, fn, fx, fy, fz, st, nx, ny, nz, vr0, vr1, vr2, dD, dvisc, k, pen, par, ft, s_h, fs, fn_out,
          status_out, dtp)
    return fx, fy, fz


@njit(cache=True, inline="always")
def _reset_row(acc):
    for j in range(OUT_W):
        acc[j] = 0.0
    acc[O_KMIN] = 1e300


@njit(cache=True, inline="always")
def _prev_work_node(s, n, fp_, o, faces, fs, mN, wn, wv, wc, mortar, v, dtp):
    """Work of last step's force on slave s (node n, last step's face fp_ >= 0, buffer o) over the half
    step with v^(n-1/2), with last step's distribution (mortar weights or the face's N_a)."""
    vm0 = vm1 = vm2 = 0.0
    if mortar and wc[s] > 0:
        for j in range(wc[s]):
            m = wn[s, j]
            vm0 += wv[s, j] * v[m, 0]
            vm1 += wv[s, j] * v[m, 1]
            vm2 += wv[s, j] * v[m, 2]
    else:
        for a in range(4):
            m = faces[fp_, a]
            vm0 += mN[o, s, a] * v[m, 0]
            vm1 += mN[o, s, a] * v[m, 1]
            vm2 += mN[o, s, a] * v[m, 2]
    return 0.5 * dtp * (fs[o, s, 0] * (v[n, 0] - vm0) + fs[o, s, 1] * (v[n, 1] - vm1)
                        + fs[o, s, 2] * (v[n, 2] - vm2))


@njit(cache=True)
def reduce_out(out, last):
    """Sum the per-chunk rows into ``last`` (max/min for the extreme columns), in a fixed order."""
    nc = out.shape[0]
    for j in range(OUT_W):
        last[j] = 0.0
    last[O_KMIN] = 1e300
    for c in range(nc):
        for j in range(OUT_W):
            x = out[c, j]
            if j == O_PENR or j == O_PEN or j == O_KMAX or j == O_DMAX or j == O_TRACK:
                if x > last[j]:
                    last[j] = x
            elif j == O_KMIN:
                if x < last[j]:
                    last[j] = x
            else:
                last[j] += x
