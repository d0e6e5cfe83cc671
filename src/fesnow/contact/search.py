"""Contact search and surface geometry kernels: the broad phase (candidate faces of each slave node),
face flags, the slave nodes' area vectors and the displacement since the last search."""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range


@njit(cache=True)
def build_candidates(slaves, faces, X, u, expand, cptr, cand, lateral=-1.0):
    """Broad phase: a uniform grid (cell about twice the mean expanded face size) hashed into a table
    twice the number of (face, cell) entries and filled by a counting sort, so that building and
    querying cost O(faces + slaves). A face goes into every cell its box (grown by ``expand``)
    overlaps; a slave node looks up its own cell and keeps the faces whose grown box holds it and,
    with ``lateral`` >= 0, that it faces: its affine natural coordinates on the face (one Newton step
    from the centre) within 1 + 2 lateral / edge length and its distance from the face's plane within
    ``expand`` (the box alone, grown equally in every direction, keeps about twice as many).

    Fills cptr (ns + 1) and cand (when large enough); returns the number of candidates."""
    nf = faces.shape[0]
    ns = slaves.shape[0]
    if nf == 0 or ns == 0:
        for s in range(ns + 1):
            cptr[s] = 0
        return 0
    bb = np.empty((nf, 6))
    lo0 = lo1 = lo2 = 1e300
    hi0 = hi1 = hi2 = -1e300
    ext = 0.0
    for f in range(nf):
        a0 = a1 = a2 = 1e300
        c0 = c1 = c2 = -1e300
        for a in range(4):
            m = faces[f, a]
            x0 = X[m, 0] + u[m, 0]
            x1 = X[m, 1] + u[m, 1]
            x2 = X[m, 2] + u[m, 2]
            a0 = min(a0, x0)
            a1 = min(a1, x1)
            a2 = min(a2, x2)
            c0 = max(c0, x0)
            c1 = max(c1, x1)
            c2 = max(c2, x2)
        bb[f, 0] = a0 - expand
        bb[f, 1] = a1 - expand
        bb[f, 2] = a2 - expand
        bb[f, 3] = c0 + expand
        bb[f, 4] = c1 + expand
        bb[f, 5] = c2 + expand
        ext += max(c0 - a0, max(c1 - a1, c2 - a2)) + 2.0 * expand
        lo0 = min(lo0, bb[f, 0])
        lo1 = min(lo1, bb[f, 1])
        lo2 = min(lo2, bb[f, 2])
        hi0 = max(hi0, bb[f, 3])
        hi1 = max(hi1, bb[f, 4])
        hi2 = max(hi2, bb[f, 5])
    h = ext / nf
    if not (h > 0.0):
        h = 1.0
    # keep the grid under about 2^40 cells
    while ((hi0 - lo0) / h + 1.0) * ((hi1 - lo1) / h + 1.0) * ((hi2 - lo2) / h + 1.0) > 1.0e12:
        h *= 2.0
    nx = int((hi0 - lo0) / h) + 1
    ny = int((hi1 - lo1) / h) + 1
    nz = int((hi2 - lo2) / h) + 1
    ne = 0
    for f in range(nf):
        i0 = int((bb[f, 0] - lo0) / h)
        i1 = min(int((bb[f, 3] - lo0) / h), nx - 1)
        j0 = int((bb[f, 1] - lo1) / h)
        j1 = min(int((bb[f, 4] - lo1) / h), ny - 1)
        k0 = int((bb[f, 2] - lo2) / h)
        k1 = min(int((bb[f, 5] - lo2) / h), nz - 1)
        ne += (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1)
    T = 1
    while T < 2 * ne:
        T *= 2
    mask = np.uint64(T - 1)
    start = np.zeros(T + 1, np.int64)
    ekey = np.empty(ne, np.int64)
    eface = np.empty(ne, np.int64)
    for sweep in range(2):
        if sweep == 1:
            for t in range(T):
                start[t + 1] += start[t]
            fill = start[:T].copy()
        for f in range(nf):
            i0 = int((bb[f, 0] - lo0) / h)
            i1 = min(int((bb[f, 3] - lo0) / h), nx - 1)
            j0 = int((bb[f, 1] - lo1) / h)
            j1 = min(int((bb[f, 4] - lo1) / h), ny - 1)
            k0 = int((bb[f, 2] - lo2) / h)
            k1 = min(int((bb[f, 5] - lo2) / h), nz - 1)
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    for k in range(k0, k1 + 1):
                        key = (i * ny + j) * nz + k
                        hb = int((np.uint64(key) * np.uint64(11400714819323198485)) >> np.uint64(20) & mask)
                        if sweep == 0:
                            start[hb + 1] += 1
                        else:
                            q = fill[hb]
                            ekey[q] = key
                            eface[q] = f
                            fill[hb] = q + 1
    cap = cand.shape[0]
    tot = 0
    cptr[0] = 0
    for s in range(ns):
        n = slaves[s]
        p0 = X[n, 0] + u[n, 0]
        p1 = X[n, 1] + u[n, 1]
        p2 = X[n, 2] + u[n, 2]
        if p0 >= lo0 and p1 >= lo1 and p2 >= lo2 and p0 <= hi0 and p1 <= hi1 and p2 <= hi2:
            i = min(int((p0 - lo0) / h), nx - 1)
            j = min(int((p1 - lo1) / h), ny - 1)
            k = min(int((p2 - lo2) / h), nz - 1)
            key = (i * ny + j) * nz + k
            hb = int((np.uint64(key) * np.uint64(11400714819323198485)) >> np.uint64(20) & mask)
            for q in range(start[hb], start[hb + 1]):
                if ekey[q] != key:
                    continue
                f = eface[q]
                if (p0 < bb[f, 0] or p1 < bb[f, 1] or p2 < bb[f, 2] or p0 > bb[f, 3] or p1 > bb[f, 4]
                        or p2 > bb[f, 5]):
                    continue
                if faces[f, 0] == n or faces[f, 1] == n or faces[f, 2] == n or faces[f, 3] == n:
                    continue
                if lateral >= 0.0 and not _faces_node(faces, f, X, u, p0, p1, p2, lateral, expand):
                    continue
                if tot < cap:
                    cand[tot] = f
                tot += 1
        cptr[s + 1] = tot
    return tot


@njit(cache=True, inline="always")
def _faces_node(faces, f, X, u, p0, p1, p2, lateral, normal):
    """Is the point within ``lateral`` of the face in its plane and within ``normal`` of the plane?
    (affine map at the face centre)."""
    c0 = c1 = c2 = 0.0
    for a in range(4):
        m = faces[f, a]
        c0 += 0.25 * (X[m, 0] + u[m, 0])
        c1 += 0.25 * (X[m, 1] + u[m, 1])
        c2 += 0.25 * (X[m, 2] + u[m, 2])
    n0, n1, n2, n3 = faces[f, 0], faces[f, 1], faces[f, 2], faces[f, 3]
    t0 = 0.25 * ((X[n1, 0] + u[n1, 0] - X[n0, 0] - u[n0, 0]) + (X[n2, 0] + u[n2, 0] - X[n3, 0] - u[n3, 0]))
    t1 = 0.25 * ((X[n1, 1] + u[n1, 1] - X[n0, 1] - u[n0, 1]) + (X[n2, 1] + u[n2, 1] - X[n3, 1] - u[n3, 1]))
    t2 = 0.25 * ((X[n1, 2] + u[n1, 2] - X[n0, 2] - u[n0, 2]) + (X[n2, 2] + u[n2, 2] - X[n3, 2] - u[n3, 2]))
    r0 = 0.25 * ((X[n3, 0] + u[n3, 0] - X[n0, 0] - u[n0, 0]) + (X[n2, 0] + u[n2, 0] - X[n1, 0] - u[n1, 0]))
    r1 = 0.25 * ((X[n3, 1] + u[n3, 1] - X[n0, 1] - u[n0, 1]) + (X[n2, 1] + u[n2, 1] - X[n1, 1] - u[n1, 1]))
    r2 = 0.25 * ((X[n3, 2] + u[n3, 2] - X[n0, 2] - u[n0, 2]) + (X[n2, 2] + u[n2, 2] - X[n1, 2] - u[n1, 2]))
    d0 = p0 - c0
    d1 = p1 - c1
    d2 = p2 - c2
    a11 = t0 * t0 + t1 * t1 + t2 * t2
    a12 = t0 * r0 + t1 * r1 + t2 * r2
    a22 = r0 * r0 + r1 * r1 + r2 * r2
    g1 = t0 * d0 + t1 * d1 + t2 * d2
    g2 = r0 * d0 + r1 * d1 + r2 * d2
    det = a11 * a22 - a12 * a12
    if not (det > 0.0):
        return True
    xi = (a22 * g1 - a12 * g2) / det
    eta = (a11 * g2 - a12 * g1) / det
    lx = 1.0 + lateral / np.sqrt(a11)  # |x_xi| is half the edge length
    le = 1.0 + lateral / np.sqrt(a22)
    # the bilinear face departs from its affine map by up to |x_xi_eta| (warp): widen by it
    w0 = 0.25 * ((X[n0, 0] + u[n0, 0]) - (X[n1, 0] + u[n1, 0]) + (X[n2, 0] + u[n2, 0]) - (X[n3, 0] + u[n3, 0]))
    w1 = 0.25 * ((X[n0, 1] + u[n0, 1]) - (X[n1, 1] + u[n1, 1]) + (X[n2, 1] + u[n2, 1]) - (X[n3, 1] + u[n3, 1]))
    w2 = 0.25 * ((X[n0, 2] + u[n0, 2]) - (X[n1, 2] + u[n1, 2]) + (X[n2, 2] + u[n2, 2]) - (X[n3, 2] + u[n3, 2]))
    warp = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    lx += warp / np.sqrt(a11)
    le += warp / np.sqrt(a22)
    if abs(xi) > lx or abs(eta) > le:
        return False
    nx = t1 * r2 - t2 * r1
    ny = t2 * r0 - t0 * r2
    nz = t0 * r1 - t1 * r0
    nl = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nl > 0.0 and abs(d0 * nx + d1 * ny + d2 * nz) / nl > normal + warp:
        return False
    return True


@njit(cache=True)
def face_flags(faces, X, u, rigid, flag):
    """flag bit 0: the face is affine (a flat parallelogram: x_xi_eta = 0 to 1e-10 of its size), so
    the projection converges in one Newton step; bit 1: a rigid facet (its nodes never move freely)."""
    for f in range(faces.shape[0]):
        n0, n1, n2, n3 = faces[f, 0], faces[f, 1], faces[f, 2], faces[f, 3]
        w = 0.0
        e = 0.0
        for i in range(3):
            a = (X[n0, i] + u[n0, i]) - (X[n1, i] + u[n1, i]) + (X[n2, i] + u[n2, i]) - (X[n3, i] + u[n3, i])
            w += a * a
            d = (X[n2, i] + u[n2, i]) - (X[n0, i] + u[n0, i])
            e += d * d
        fl = 2 if rigid[f] else 0
        if w <= 1e-20 * e:
            fl |= 1
        flag[f] = fl


@njit(cache=True)
def node_area_vectors(faces, faces_loc, X, u, avec, fnorm):
    """avec[k] = sum over the faces holding list node k of a quarter of the face's area vector
    (d1 x d2 / 2 with the diagonals), at the current coordinates. faces (nf, 4) global node ids,
    faces_loc the same faces as indices into the node list (-1: not in the list)."""
    for k in range(avec.shape[0]):
        avec[k, 0] = 0.0
        avec[k, 1] = 0.0
        avec[k, 2] = 0.0
    for f in range(faces.shape[0]):
        n0, n1, n2, n3 = faces[f, 0], faces[f, 1], faces[f, 2], faces[f, 3]
        d10 = X[n2, 0] + u[n2, 0] - X[n0, 0] - u[n0, 0]
        d11 = X[n2, 1] + u[n2, 1] - X[n0, 1] - u[n0, 1]
        d12 = X[n2, 2] + u[n2, 2] - X[n0, 2] - u[n0, 2]
        d20 = X[n3, 0] + u[n3, 0] - X[n1, 0] - u[n1, 0]
        d21 = X[n3, 1] + u[n3, 1] - X[n1, 1] - u[n1, 1]
        d22 = X[n3, 2] + u[n3, 2] - X[n1, 2] - u[n1, 2]
        c0 = 0.125 * (d11 * d22 - d12 * d21)
        c1 = 0.125 * (d12 * d20 - d10 * d22)
        c2 = 0.125 * (d10 * d21 - d11 * d20)
        cl = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        if cl > 0.0:
            fnorm[f, 0] = c0 / cl
            fnorm[f, 1] = c1 / cl
            fnorm[f, 2] = c2 / cl
        for a in range(4):
            k = faces_loc[f, a]
            if k >= 0:
                avec[k, 0] += c0
                avec[k, 1] += c1
                avec[k, 2] += c2


@njit(parallel=True, cache=True)
def max_displacement(nodes, u, u_ref, out):
    """out[c] = max |u - u_ref| over the chunk c of nodes (fixed chunks)."""
    nn = nodes.shape[0]
    nch = out.shape[0]
    for c in prange(nch):
        m = 0.0
        k0, k1 = chunk_range(c, nn, nch)
        for k in range(k0, k1):
            n = nodes[k]
            d = ((u[n, 0] - u_ref[k, 0]) ** 2 + (u[n, 1] - u_ref[k, 1]) ** 2 + (u[n, 2] - u_ref[k, 2]) ** 2)
            if d > m:
                m = d
        out[c] = np.sqrt(m)


@njit(cache=True)
def max_displacement_serial(nodes, u, u_ref):
    m = 0.0
    for k in range(nodes.shape[0]):
        n = nodes[k]
        d = (u[n, 0] - u_ref[k, 0]) ** 2 + (u[n, 1] - u_ref[k, 1]) ** 2 + (u[n, 2] - u_ref[k, 2]) ** 2
        if d > m:
            m = d
    return np.sqrt(m)


@njit(cache=True)
def snapshot(nodes, u, u_ref):
    for k in range(nodes.shape[0]):
        n = nodes[k]
        u_ref[k, 0] = u[n, 0]
        u_ref[k, 1] = u[n, 1]
        u_ref[k, 2] = u[n, 2]
