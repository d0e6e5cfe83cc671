"""Node-to-face penalty contact (``kernels.py`` describes the method): the kernel, the scatter of
its forces, the mortar weights of a slave node's patch and the work of last step's forces."""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range

from .kernels import (MAXIT, NO_REJECT, O_DMAX, O_WORK, P_DEPTH, P_DTPREV, P_EDGES, P_MORTAR, P_SKIPPREV, P_TOL, _contact_node,
                      _node_winv, _open_node, _prev_work_node, _reset_row, _tracked_gap, offset_edge_gap, project_quad)


@njit(parallel=True, cache=True)
def node_face_contact(slaves, s_avec, nptr, nidx, fnorm, fkel, s_h, s_off, faces, f_kel, f_depth, f_off, f_flag, cptr, cand, X, u, v,
                      mass,
                      bc_map, par, law_id, fp, ft, slip, kfz, xi_last, face_last, fs, mface, mN, wn, wv, wc, b,
                      fn_out, gap_out, status_out, area_out, u_build, track, xs, out):
    """Node-to-face penalty contact of the slave nodes against the master faces (module docstring).

    track: the tracked penetration per slave (``kernels._tracked_gap``).

    Writes this step's slave force fs[b, s], master face mface[b, s] (-1: open) and weights mN[b, s];
    fs[1-b], mface[1-b], mN[1-b] hold last step's (for the work). With par[P_MORTAR] the master side
    (reaction, relative velocity, effective mass) uses the node's mortar weights wn, wv, wc instead of
    the closest face's shape functions (where it has them)."""
    ns = slaves.shape[0]
    nch = out.shape[0]
    o = 1 - b
    tol = par[P_TOL]
    dtp = par[P_DTPREV]
    mortar = par[P_MORTAR] > 0.0
    skip_prev = par[P_SKIPPREV] > 0.0
    edges = par[P_EDGES] > 0.0
    for c in prange(nch):
        s0, s1 = chunk_range(c, ns, nch)
        xq = xs[c]
        acc = out[c]
        _reset_row(acc)
        dmax = 0.0
        for s in range(s0, s1):
            n = slaves[s]
            p0 = X[n, 0] + u[n, 0]
            p1 = X[n, 1] + u[n, 1]
            p2 = X[n, 2] + u[n, 2]
            dd = (u[n, 0] - u_build[s, 0]) ** 2 + (u[n, 1] - u_build[s, 1]) ** 2 + (u[n, 2] - u_build[s, 2]) ** 2
            if dd > dmax:
                dmax = dd
            # work of last step's force over this half step
            fp_ = mface[o, s]
            if fp_ >= 0 and not skip_prev:
                acc[O_WORK] += _prev_work_node(s, n, fp_, o, faces, fs, mN, wn, wv, wc, mortar, v, dtp)
            best = -1
            bg = 0.0
            bxi = 0.0
            bet = 0.0
            bn0 = bn1 = bn2 = 0.0
            bd = 1e300
            deep = False  # a face rejected as too deep: the node is inside, not away
            eb = -1  # the deepest offset edge (offset_edge_gap)
            eg = 0.0
            exi = eet = en0 = en1 = en2 = 0.0
            a0 = s_avec[s, 0]
            a1 = s_avec[s, 1]
            a2 = s_avec[s, 2]
            al = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            for kk in range(cptr[s], cptr[s + 1]):
                f = cand[kk]
                if faces[f, 0] == n or faces[f, 1] == n or faces[f, 2] == n or faces[f, 3] == n:
                    continue
                for a in range(4):
                    m = faces[f, a]
                    xq[a, 0] = X[m, 0] + u[m, 0]
                    xq[a, 1] = X[m, 1] + u[m, 1]
                    xq[a, 2] = X[m, 2] + u[m, 2]
                if f == face_last[s]:
                    xi0 = xi_last[s, 0]
                    et0 = xi_last[s, 1]
                else:
                    xi0 = 0.0
                    et0 = 0.0
                xi, eta, cx, cy, cz, nx, ny, nz = project_quad(xq, p0, p1, p2, xi0, et0, 1.5,
                                                               1 if (f_flag[f] & 1) else 6)
                off = f_off[f] + s_off[s]
                if abs(xi) > 1.0 + tol or abs(eta) > 1.0 + tol:
                    if edges and off > 0.0:  # the rounded edge of an offset face: a fallback where no face is penetrated
                        g, nx, ny, nz = offset_edge_gap(xq, xi, eta, p0, p1, p2, cx, cy, cz, nx, ny, nz, off, tol)
                        if g < eg and nx * a0 + ny * a1 + nz * a2 <= -0.1 * al:
                            eg = g
                            eb = f
                            exi = xi
                            eet = eta
                            en0 = nx
                            en1 = ny
                            en2 = nz
                    continue
                if nx * a0 + ny * a1 + nz * a2 > -0.1 * al:
                    continue
                g = (p0 - cx) * nx + (p1 - cy) * ny + (p2 - cz) * nz - f_off[f] - s_off[s]
                if g < -par[P_DEPTH] * f_depth[f]:
                    deep = True
                    continue
                d = abs(g)
                if d < bd:
                    bd = d
                    best = f
                    bg = g
                    bxi = xi
                    bet = eta
                    bn0 = nx
                    bn1 = ny
                    bn2 = nz
            if eg < 0.0 and (best < 0 or bg >= 0.0):  # penetrates an offset edge and no face
                best = eb
                bg = eg
                bxi = exi
                bet = eet
                bn0 = en0
                bn1 = en1
                bn2 = en2
            g_prev = gap_out[s]
            gap_out[s] = bg if best >= 0 else 1e300
            if best >= 0:
                face_last[s] = best
                xi_last[s, 0] = min(1.0, max(-1.0, bxi))
                xi_last[s, 1] = min(1.0, max(-1.0, bet))
                bg = _tracked_gap(acc, s, bg, g_prev, f_depth[best], par, track)
            elif not deep:
                track[s] = 0.0
            if best < 0 or bg >= 0.0:
                _open_node(s, b, kfz, ft, fs, fn_out, status_out)
                mface[b, s] = -1
                continue
            xc = xi_last[s, 0]
            ec = xi_last[s, 1]
            w0 = 0.25 * (1.0 - xc) * (1.0 - ec)
            w1 = 0.25 * (1.0 + xc) * (1.0 - ec)
            w2 = 0.25 * (1.0 + xc) * (1.0 + ec)
            w3 = 0.25 * (1.0 - xc) * (1.0 + ec)
            mN[b, s, 0] = w0
            mN[b, s, 1] = w1
            mN[b, s, 2] = w2
            mN[b, s, 3] = w3
            mface[b, s] = best
            winv = _node_winv(n, mass, bc_map)
            vm0 = vm1 = vm2 = 0.0
            if mortar and wc[s] > 0:
                for j in range(wc[s]):
                    m = wn[s, j]
                    w = wv[s, j]
                    winv += w * w * _node_winv(m, mass, bc_map)
                    vm0 += w * v[m, 0]
                    vm1 += w * v[m, 1]
                    vm2 += w * v[m, 2]
            else:
                rigid = (f_flag[best] & 2) != 0
                for a in range(4):
                    m = faces[best, a]
                    w = mN[b, s, a]
                    if not rigid:
                        winv += w * w * _node_winv(m, mass, bc_map)
                    vm0 += w * v[m, 0]
                    vm1 += w * v[m, 1]
                    vm2 += w * v[m, 2]
            mstar = 1.0 / winv if winv > 0.0 else 1e301
            area = -(bn0 * a0 + bn1 * a1 + bn2 * a2)
            if al == 0.0:  # a slave without faces (a material point): a cube of side s_h facing the master
                area = s_h[s] * s_h[s]
            area_out[s] = area
            _contact_node(acc, s, b, n, -bg, bn0, bn1, bn2, f_kel[best], area, mstar, vm0, vm1, vm2, v, par, law_id,
                          fp, ft, slip, kfz, nptr, nidx, fnorm, fkel, s_h, fs, fn_out, status_out, dtp)
        acc[O_DMAX] = np.sqrt(dmax)


@njit(cache=True)
def scatter_node_face(slaves, faces, fs, mface, mN, wn, wv, wc, mortar, b, f):
    """f[slave] += fs, f[master node a] -= N_a fs (or the mortar weights) (serial: a fixed order, no
    races)."""
    for s in range(slaves.shape[0]):
        n = slaves[s]
        f0 = fs[b, s, 0]
        f1 = fs[b, s, 1]
        f2 = fs[b, s, 2]
        mf = mface[b, s]
        if mf < 0:
            continue
        f[n, 0] += f0
        f[n, 1] += f1
        f[n, 2] += f2
        if mortar and wc[s] > 0:
            for j in range(wc[s]):
                m = wn[s, j]
                w = wv[s, j]
                f[m, 0] -= w * f0
                f[m, 1] -= w * f1
                f[m, 2] -= w * f2
        else:
            for a in range(4):
                m = faces[mf, a]
                w = mN[b, s, a]
                f[m, 0] -= w * f0
                f[m, 1] -= w * f1
                f[m, 2] -= w * f2


@njit(cache=True)
def mortar_node_weights(s_faces, s_faces_loc, dual, X, u, faces, cptr, cand, nsub, expand, wn, wv, wc):
    """Mortar weights of each slave node's patch on the master nodes, for the ``mortar`` distribution:
    W_sb = sum_f int_f Phi_s N_b dA / sum_f int_f N_s dA over the slave faces f around s (Phi_s the
    dual basis of face f, coefficients ``dual[f]``), integrated with nsub x nsub sub-cells of 2 x 2
    Gauss points projected on the candidate master faces (those of the face's slave nodes). Points
    that find no master face within ``expand`` (or lie on faces that do not face the master) do not
    count, and each node's weights are normalised to sum 1. Writes wn (ns, MW) master node ids, wv (ns, MW) weights, wc (ns) counts (0: no weight,
    the node falls back to the shape functions of its closest face)."""
    ns = wc.shape[0]
    MW = wn.shape[1]
    for s in range(ns):
        wc[s] = 0
    den = np.zeros(ns)
    xq = np.zeros((4, 3))
    xs = np.zeros((4, 3))
    g = 1.0 / np.sqrt(3.0)
    h = 1.0 / nsub
    for f in range(s_faces.shape[0]):
        for a in range(4):
            m = s_faces[f, a]
            xs[a, 0] = X[m, 0] + u[m, 0]
            xs[a, 1] = X[m, 1] + u[m, 1]
            xs[a, 2] = X[m, 2] + u[m, 2]
        for ci in range(nsub):
            for cj in range(nsub):
                for q in range(4):
                    xi = -1.0 + (2.0 * ci + 1.0) * h + (g * h if (q == 1 or q == 2) else -g * h)
                    et = -1.0 + (2.0 * cj + 1.0) * h + (g * h if q >= 2 else -g * h)
                    N0 = 0.25 * (1.0 - xi) * (1.0 - et)
                    N1 = 0.25 * (1.0 + xi) * (1.0 - et)
                    N2 = 0.25 * (1.0 + xi) * (1.0 + et)
                    N3 = 0.25 * (1.0 - xi) * (1.0 + et)
                    p0 = N0 * xs[0, 0] + N1 * xs[1, 0] + N2 * xs[2, 0] + N3 * xs[3, 0]
                    p1 = N0 * xs[0, 1] + N1 * xs[1, 1] + N2 * xs[2, 1] + N3 * xs[3, 1]
                    p2 = N0 * xs[0, 2] + N1 * xs[1, 2] + N2 * xs[2, 2] + N3 * xs[3, 2]
                    # jacobian |x_xi x x_eta| h^2
                    t0 = 0.25 * ((1 - et) * (xs[1, 0] - xs[0, 0]) + (1 + et) * (xs[2, 0] - xs[3, 0]))
                    t1 = 0.25 * ((1 - et) * (xs[1, 1] - xs[0, 1]) + (1 + et) * (xs[2, 1] - xs[3, 1]))
                    t2 = 0.25 * ((1 - et) * (xs[1, 2] - xs[0, 2]) + (1 + et) * (xs[2, 2] - xs[3, 2]))
                    r0 = 0.25 * ((1 - xi) * (xs[3, 0] - xs[0, 0]) + (1 + xi) * (xs[2, 0] - xs[1, 0]))
                    r1 = 0.25 * ((1 - xi) * (xs[3, 1] - xs[0, 1]) + (1 + xi) * (xs[2, 1] - xs[1, 1]))
                    r2 = 0.25 * ((1 - xi) * (xs[3, 2] - xs[0, 2]) + (1 + xi) * (xs[2, 2] - xs[1, 2]))
                    c0 = t1 * r2 - t2 * r1
                    c1 = t2 * r0 - t0 * r2
                    c2 = t0 * r1 - t1 * r0
                    dA = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2) * h * h
                    # closest inside projection among the candidates of the face's slave nodes
                    best = -1
                    bd = 1e300
                    bx = be = 0.0
                    for a in range(4):
                        sl = s_faces_loc[f, a]
                        if sl < 0:
                            continue
                        for kk in range(cptr[sl], cptr[sl + 1]):
                            mf = cand[kk]
                            for b in range(4):
                                m = faces[mf, b]
                                xq[b, 0] = X[m, 0] + u[m, 0]
                                xq[b, 1] = X[m, 1] + u[m, 1]
                                xq[b, 2] = X[m, 2] + u[m, 2]
                            mx, me, cx, cy, cz, nx, ny, nz = project_quad(xq, p0, p1, p2, 0.0, 0.0, NO_REJECT, MAXIT)
                            if abs(mx) > 1.0 + 1e-9 or abs(me) > 1.0 + 1e-9:
                                continue
                            if nx * c0 + ny * c1 + nz * c2 >= 0.0:
                                continue
                            d = abs((p0 - cx) * nx + (p1 - cy) * ny + (p2 - cz) * nz)
                            if d < bd and d <= expand:
                                bd = d
                                best = mf
                                bx = min(1.0, max(-1.0, mx))
                                be = min(1.0, max(-1.0, me))
                    Ns = (N0, N1, N2, N3)
                    for a in range(4):
                        sl = s_faces_loc[f, a]
                        if sl < 0:
                            continue
                        den[sl] += Ns[a] * dA
                        if best < 0:
                            continue
                        phi = dual[f, a, 0] * N0 + dual[f, a, 1] * N1 + dual[f, a, 2] * N2 + dual[f, a, 3] * N3
                        for b in range(4):
                            Nb = 0.25 * (1.0 + (1.0 if (b == 1 or b == 2) else -1.0) * bx) * \
                                (1.0 + (1.0 if b >= 2 else -1.0) * be)
                            val = phi * Nb * dA
                            m = faces[best, b]
                            found = False
                            for j in range(wc[sl]):
                                if wn[sl, j] == m:
                                    wv[sl, j] += val
                                    found = True
                                    break
                            if not found and wc[sl] < MW:
                                wn[sl, wc[sl]] = m
                                wv[sl, wc[sl]] = val
                                wc[sl] += 1
    for s in range(ns):
        tot = 0.0
        for j in range(wc[s]):
            tot += wv[s, j]
        if tot <= 1e-12 * den[s]:
            wc[s] = 0  # no point of the patch over the master: fall back to the closest face
            continue
        for j in range(wc[s]):
            wv[s, j] /= tot


@njit(cache=True)
def prev_work(slaves, faces, fs, mface, mN, wn, wv, wc, mortar, b, v, dtp):
    """Work of last step's forces (buffer 1 - b) over the half step with v^(n-1/2), with last step's
    distribution (called before a rebuild replaces the mortar weights)."""
    o = 1 - b
    w = 0.0
    for s in range(slaves.shape[0]):
        fp_ = mface[o, s]
        if fp_ < 0:
            continue
        w += _prev_work_node(s, slaves[s], fp_, o, faces, fs, mN, wn, wv, wc, mortar, v, dtp)
    return w
