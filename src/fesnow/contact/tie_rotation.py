"""The rotational part of a tie (shell slaves): the master patch of each tied shell node and the kernels
that make its rotation follow the patch's rigid spin and hand its moment on (``tie.py`` describes the
method)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import MAXIT, NO_REJECT, project_quad
from .tie_weights import _candidates


@njit(cache=True)
def _patch_faces(P, Nrm, faces, X, cptr, cand, tol, out, cnt):
    """Every candidate face that holds the projection of point q (inside, within tol, its normal within
    60 degrees of +-Nrm[q]; a zero Nrm accepts any), at most out.shape[1] of them."""
    xq = np.zeros((4, 3))
    for q in range(P.shape[0]):
        cnt[q] = 0
        nl = np.sqrt(Nrm[q, 0] ** 2 + Nrm[q, 1] ** 2 + Nrm[q, 2] ** 2)
        for kk in range(cptr[q], cptr[q + 1]):
            f = cand[kk]
            for a in range(4):
                for i in range(3):
                    xq[a, i] = X[faces[f, a], i]
            xi, eta, cx, cy, cz, nx, ny, nz = project_quad(xq, P[q, 0], P[q, 1], P[q, 2], 0.0, 0.0, NO_REJECT, MAXIT)
            if abs(xi) > 1.0 + 1e-6 or abs(eta) > 1.0 + 1e-6:
                continue
            if nl > 0.0 and abs(nx * Nrm[q, 0] + ny * Nrm[q, 1] + nz * Nrm[q, 2]) < 0.5 * nl:
                continue
            d = np.sqrt((P[q, 0] - cx) ** 2 + (P[q, 1] - cy) ** 2 + (P[q, 2] - cz) ** 2)
            if d <= tol and cnt[q] < out.shape[1]:
                out[q, cnt[q]] = f
                cnt[q] += 1


def rotation_patches(nodes, master_faces, X, tol, normals=None):
    """Master patch of each node for the rotational tie: the nodes of the master faces that hold its
    projection (two faces for a node over a face edge, four over a vertex). Returns a CSR (ptr, col).
    Raises ValueError for a node without a face or whose patch is collinear (no rigid fit)."""
    nodes = np.asarray(nodes, np.int64)
    P = np.ascontiguousarray(X[nodes])
    cptr, cand = _candidates(P, master_faces, X, tol)
    out = np.full((len(nodes), 8), -1, np.int64)
    cnt = np.zeros(len(nodes), np.int64)
    Nrm = np.zeros((len(nodes), 3)) if normals is None else np.ascontiguousarray(normals, float)
    _patch_faces(P, Nrm, master_faces, X, cptr, cand, tol, out, cnt)
    if normals is not None and (cnt == 0).any():  # an edge standing on the face: its normal is in-plane
        miss = np.nonzero(cnt == 0)[0]
        o2, c2 = np.full((miss.size, 8), -1, np.int64), np.zeros(miss.size, np.int64)
        cp2, ca2 = _candidates(P[miss], master_faces, X, tol)
        _patch_faces(np.ascontiguousarray(P[miss]), np.zeros((miss.size, 3)), master_faces, X, cp2, ca2, tol, o2, c2)
        out[miss], cnt[miss] = o2, c2
    ptr = [0]
    col = []
    for k in range(len(nodes)):  # set-up only
        if cnt[k] == 0:
            raise ValueError(f"shell node {int(nodes[k])}: no master face within the tolerance for its rotation")
        pn = np.unique(master_faces[out[k, :cnt[k]]])
        r = X[pn] - X[pn].mean(axis=0)
        J = (r * r).sum() * np.eye(3) - r.T @ r
        ev = np.linalg.eigvalsh(J)
        if ev[0] <= 1e-8 * ev[-1]:
            raise ValueError(f"shell node {int(nodes[k])}: its master patch {pn.tolist()} is collinear (no rigid "
                             "fit of its rotation)")
        col.append(pn)
        ptr.append(ptr[-1] + pn.size)
    return np.asarray(ptr, np.int64), (np.concatenate(col) if col else np.zeros(0, np.int64)).astype(np.int64)


@njit(cache=True)
def _gather_slave_moments(kk, ee, aa, me, mom):
    for p in range(kk.shape[0]):
        k = kk[p]
        mom[k, 0] += me[ee[p], aa[p], 0]
        mom[k, 1] += me[ee[p], aa[p], 1]
        mom[k, 2] += me[ee[p], aa[p], 2]


@njit(cache=True)
def _rot_forces(pptr, pcol, X, u, mom, fext, Jinv, xc):
    """Patch fits at x^n (centroid xc, J^-1) and the moment transfer f_a = (J^-1 T_s) x r_a, T_s = -mom_s."""
    for k in range(pptr.shape[0] - 1):
        p0 = pptr[k]
        p1 = pptr[k + 1]
        c0 = c1 = c2 = 0.0
        for p in range(p0, p1):
            b = pcol[p]
            c0 += X[b, 0] + u[b, 0]
            c1 += X[b, 1] + u[b, 1]
            c2 += X[b, 2] + u[b, 2]
        nb = p1 - p0
        c0 /= nb
        c1 /= nb
        c2 /= nb
        xc[k, 0] = c0
        xc[k, 1] = c1
        xc[k, 2] = c2
        j00 = j11 = j22 = j01 = j02 = j12 = 0.0
        for p in range(p0, p1):
            b = pcol[p]
            r0 = X[b, 0] + u[b, 0] - c0
            r1 = X[b, 1] + u[b, 1] - c1
            r2 = X[b, 2] + u[b, 2] - c2
            j00 += r1 * r1 + r2 * r2
            j11 += r0 * r0 + r2 * r2
            j22 += r0 * r0 + r1 * r1
            j01 -= r0 * r1
            j02 -= r0 * r2
            j12 -= r1 * r2
        a00 = j11 * j22 - j12 * j12
        a01 = j02 * j12 - j01 * j22
        a02 = j01 * j12 - j02 * j11
        a11 = j00 * j22 - j02 * j02
        a12 = j01 * j02 - j00 * j12
        a22 = j00 * j11 - j01 * j01
        det = j00 * a00 + j01 * a01 + j02 * a02
        idet = 1.0 / det
        Jinv[k, 0, 0] = a00 * idet
        Jinv[k, 0, 1] = a01 * idet
        Jinv[k, 0, 2] = a02 * idet
        Jinv[k, 1, 0] = a01 * idet
        Jinv[k, 1, 1] = a11 * idet
        Jinv[k, 1, 2] = a12 * idet
        Jinv[k, 2, 0] = a02 * idet
        Jinv[k, 2, 1] = a12 * idet
        Jinv[k, 2, 2] = a22 * idet
        t0 = -mom[k, 0]
        t1 = -mom[k, 1]
        t2 = -mom[k, 2]
        w0 = Jinv[k, 0, 0] * t0 + Jinv[k, 0, 1] * t1 + Jinv[k, 0, 2] * t2
        w1 = Jinv[k, 1, 0] * t0 + Jinv[k, 1, 1] * t1 + Jinv[k, 1, 2] * t2
        w2 = Jinv[k, 2, 0] * t0 + Jinv[k, 2, 1] * t1 + Jinv[k, 2, 2] * t2
        for p in range(p0, p1):
            b = pcol[p]
            r0 = X[b, 0] + u[b, 0] - c0
            r1 = X[b, 1] + u[b, 1] - c1
            r2 = X[b, 2] + u[b, 2] - c2
            fext[b, 0] += w1 * r2 - w2 * r1
            fext[b, 1] += w2 * r0 - w0 * r2
            fext[b, 2] += w0 * r1 - w1 * r0


@njit(cache=True)
def _rot_velocities(pptr, pcol, Jinv, xc, X, u, v, mass, fext, fint, g, bc_map, bc_vel, alpha, dt_prev, dt,
                    restart, ridx, rbc_vel):
    """omega_s^(n+1/2) = J^-1 sum_a r_a x v_a^(n+1/2) with the masters' new velocities predicted as in
    :func:`_slave_velocities`; written into the shell registry's prescribed velocities."""
    dta = 0.5 * (dt_prev + dt)
    cd1 = 1.0 - 0.5 * alpha * dta
    cd2 = 1.0 / (1.0 + 0.5 * alpha * dta)
    vb = np.zeros(3)
    for k in range(pptr.shape[0] - 1):
        s0 = s1 = s2 = 0.0
        for p in range(pptr[k], pptr[k + 1]):
            b = pcol[p]
            for d in range(3):
                j = bc_map[b, d]
                if j >= 0:
                    vb[d] = bc_vel[j]
                else:
                    mb = mass[b]
                    a = (fext[b, d] + mb * g[d] - fint[b, d]) / mb
                    vo = -0.5 * dt_prev * a if restart else v[b, d]
                    vb[d] = (cd1 * vo + dta * a) * cd2
            r0 = X[b, 0] + u[b, 0] - xc[k, 0]
            r1 = X[b, 1] + u[b, 1] - xc[k, 1]
            r2 = X[b, 2] + u[b, 2] - xc[k, 2]
            s0 += r1 * vb[2] - r2 * vb[1]
            s1 += r2 * vb[0] - r0 * vb[2]
            s2 += r0 * vb[1] - r1 * vb[0]
        for d in range(3):
            rbc_vel[ridx[k, d]] = Jinv[k, d, 0] * s0 + Jinv[k, d, 1] * s1 + Jinv[k, d, 2] * s2


@njit(cache=True)
def _zero_inertia(inertia, idx) -> bool:
    hit = False
    for k in range(idx.shape[0]):
        if inertia[idx[k]] != 0.0:
            inertia[idx[k]] = 0.0
            hit = True
    return hit
