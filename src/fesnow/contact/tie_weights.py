"""Tie weights W_sb of the slave nodes on the master nodes (CSR): ``node`` (the slave's own projection),
``mortar`` (dual-basis mortar on the slave faces) and, for shell slaves, faces and free edges (line
mortar); ``tie.py`` describes the methods."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import MAXIT, NO_REJECT, project_quad
from .search import build_candidates


@njit(cache=True)
def _project_points(P, Nrm, faces, X, cptr, cand, tol, face_out, xi_out, gap_out):
    """Closest inside projection of each point of P on the candidate master faces whose normal
    opposes the point's slave normal Nrm (n_m . n_s < -0.5; a zero Nrm accepts any face)."""
    xq = np.zeros((4, 3))
    for q in range(P.shape[0]):
        best = -1
        bd = 1e300
        bx = be = bg = 0.0
        for kk in range(cptr[q], cptr[q + 1]):
            f = cand[kk]
            for a in range(4):
                for i in range(3):
                    xq[a, i] = X[faces[f, a], i]
            xi, eta, cx, cy, cz, nx, ny, nz = project_quad(xq, P[q, 0], P[q, 1], P[q, 2], 0.0, 0.0, NO_REJECT, MAXIT)
            if abs(xi) > 1.0 + 1e-6 or abs(eta) > 1.0 + 1e-6:
                continue
            nl = np.sqrt(Nrm[q, 0] ** 2 + Nrm[q, 1] ** 2 + Nrm[q, 2] ** 2)
            if nl > 0.0 and nx * Nrm[q, 0] + ny * Nrm[q, 1] + nz * Nrm[q, 2] > -0.5 * nl:
                continue
            d = np.sqrt((P[q, 0] - cx) ** 2 + (P[q, 1] - cy) ** 2 + (P[q, 2] - cz) ** 2)
            if d < bd:
                bd = d
                best = f
                bx = min(1.0, max(-1.0, xi))
                be = min(1.0, max(-1.0, eta))
                bg = (P[q, 0] - cx) * nx + (P[q, 1] - cy) * ny + (P[q, 2] - cz) * nz
        if best >= 0 and bd <= tol:
            face_out[q] = best
            xi_out[q, 0] = bx
            xi_out[q, 1] = be
            gap_out[q] = bg
        else:
            face_out[q] = -1


def _candidates(P, faces, X, expand):
    """Broad phase for arbitrary points P against faces at coordinates X."""
    nn = X.shape[0]
    Xa = np.vstack([X, P])
    ids = nn + np.arange(P.shape[0])
    cptr = np.zeros(P.shape[0] + 1, np.int64)
    cand = np.zeros(max(16, 8 * P.shape[0]), np.int64)
    u0 = np.zeros_like(Xa)
    while True:
        n = build_candidates(ids, faces, Xa, u0, expand, cptr, cand, -1.0)  # lateral given: one signature
        if n <= cand.size:
            return cptr, cand
        cand = np.zeros(int(1.5 * n) + 16, np.int64)


def quad_shape(xi, eta):
    """The bilinear shape functions N_1..N_4 at (xi, eta) (arrays): (..., 4)."""
    return np.stack([0.25 * (1 - xi) * (1 - eta), 0.25 * (1 + xi) * (1 - eta), 0.25 * (1 + xi) * (1 + eta),
                     0.25 * (1 - xi) * (1 + eta)], axis=-1)


def project_points(P, faces, X, tol, normals=None):
    """Closest inside projection of each point of P (n, 3) on the bilinear faces (node ids into X) within
    ``tol``: (face (n,), -1 where none; natural coordinates xi (n, 2); signed gap (n,)). ``normals``
    (n, 3): only faces whose normal opposes a point's count (None: any face)."""
    cptr, cand = _candidates(P, faces, X, tol)
    nq = P.shape[0]
    face = np.full(nq, -1, np.int64)
    xi = np.zeros((nq, 2))
    gap = np.zeros(nq)
    Nrm = np.zeros((nq, 3)) if normals is None else np.ascontiguousarray(normals, float)
    _project_points(P, Nrm, faces, X, cptr, cand, tol, face, xi, gap)
    return face, xi, gap


def node_weights(slave_nodes, master_faces, X, tol, normals=None):
    """W_sb = N_b(xi_s) of each slave node's projection: (slaves kept, CSR ptr, master nodes, weights).
    ``normals`` (ns, 3): the slave nodes' outward area vectors (only opposing master faces count)."""
    face, xi, _ = project_points(X[slave_nodes], master_faces, X, tol, normals)
    ok = face >= 0
    N = quad_shape(xi[ok, 0], xi[ok, 1])
    rows = np.repeat(np.arange(ok.sum()), 4)
    return _csr(slave_nodes[ok], rows, master_faces[face[ok]].reshape(-1), N.reshape(-1))


def face_dual_coefficients(faces, X) -> np.ndarray:
    """A = D M^-1 per face (nf, 4, 4), so that Phi_i = sum_j A_ij N_j is the dual basis of the bilinear
    shape functions on the face (int Phi_i N_j = delta_ij int N_j), from 3 x 3 Gauss points."""
    g = np.sqrt(0.6)
    p1 = np.array([-g, 0.0, g])
    w1 = np.array([5.0, 8.0, 5.0]) / 9.0
    XI, ETA = np.meshgrid(p1, p1, indexing="ij")
    xi, eta = XI.ravel(), ETA.ravel()
    wq = np.outer(w1, w1).ravel()
    N = quad_shape(xi, eta)
    dN_dxi = np.stack([-0.25 * (1 - eta), 0.25 * (1 - eta), 0.25 * (1 + eta), -0.25 * (1 + eta)], axis=-1)
    dN_deta = np.stack([-0.25 * (1 - xi), -0.25 * (1 + xi), 0.25 * (1 + xi), 0.25 * (1 - xi)], axis=-1)
    xe = X[np.asarray(faces, np.int64)]
    t1 = np.einsum("qa,fai->fqi", dN_dxi, xe)
    t2 = np.einsum("qa,fai->fqi", dN_deta, xe)
    dA = np.linalg.norm(np.cross(t1, t2), axis=2) * wq[None, :]
    Me = np.einsum("qi,qj,fq->fij", N, N, dA)
    De = np.einsum("qi,fq->fi", N, dA)
    return np.ascontiguousarray(De[:, :, None] * np.linalg.inv(Me))


def mortar_weights(slave_faces, master_faces, X, tol, nsub: int = 4, min_coverage: float = 0.5):
    """Dual-mortar weights (module docstring) for the nodes of ``slave_faces``."""
    slave_faces = np.asarray(slave_faces, np.int64)
    g = 1.0 / np.sqrt(3.0)
    # sub-cell Gauss points on [-1, 1]^2
    c = -1.0 + (2.0 * np.arange(nsub) + 1.0) / nsub
    h = 1.0 / nsub
    pts1 = np.concatenate([c - g * h, c + g * h])
    XI, ETA = np.meshgrid(pts1, pts1, indexing="ij")
    xi, eta = XI.ravel(), ETA.ravel()
    wq = np.full(xi.size, h * h)  # each sub-cell [2h]^2 with 4 unit-weight points of jac h^2
    N = quad_shape(xi, eta)  # (nq, 4)
    dN_dxi = np.stack([-0.25 * (1 - eta), 0.25 * (1 - eta), 0.25 * (1 + eta), -0.25 * (1 + eta)], axis=-1)
    dN_deta = np.stack([-0.25 * (1 - xi), -0.25 * (1 + xi), 0.25 * (1 + xi), 0.25 * (1 - xi)], axis=-1)
    xe = X[slave_faces]  # (nf, 4, 3)
    P = np.einsum("qa,fai->fqi", N, xe)
    t1 = np.einsum("qa,fai->fqi", dN_dxi, xe)
    t2 = np.einsum("qa,fai->fqi", dN_deta, xe)
    dA = np.linalg.norm(np.cross(t1, t2), axis=2) * wq[None, :]  # (nf, nq)
    Me = np.einsum("qi,qj,fq->fij", N, N, dA)
    De = np.einsum("qi,fq->fi", N, dA)
    Ae = De[:, :, None] * np.linalg.inv(Me)  # dual coefficients: Phi_i = sum_j A_ij N_j
    Phi = np.einsum("fij,qj->fqi", Ae, N)  # (nf, nq, 4)
    nf, nq = P.shape[0], P.shape[1]
    Pf = P.reshape(-1, 3)
    cptr, cand = _candidates(Pf, master_faces, X, tol)
    face = np.full(Pf.shape[0], -1, np.int64)
    xim = np.zeros((Pf.shape[0], 2))
    gap = np.zeros(Pf.shape[0])
    Nrm = np.ascontiguousarray(np.cross(t1, t2).reshape(-1, 3))  # slave face normal at each point
    _project_points(Pf, Nrm, master_faces, X, cptr, cand, tol, face, xim, gap)
    face = face.reshape(nf, nq)
    ok = face >= 0
    Nm = quad_shape(xim[:, 0], xim[:, 1]).reshape(nf, nq, 4)
    # D_s (coverage reference) over all points, M_sb over the projected ones
    snodes, inv = np.unique(slave_faces.reshape(-1), return_inverse=True)
    inv = inv.reshape(nf, 4)
    facing = ok.any(axis=1)  # coverage reference: the faces that face the master (a part's side faces do not)
    return _assemble(snodes, inv, De, facing, ok, Phi, Nm, dA, face, master_faces, X.shape[0], min_coverage)


def _csr(slaves, rows, cols, vals):
    order = np.lexsort((cols, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    ns = len(slaves)
    ptr = np.zeros(ns + 1, np.int64)
    np.add.at(ptr, rows + 1, 1)
    ptr = np.cumsum(ptr)
    # merge duplicates (the node method can give one master node twice on a degenerate face)
    return np.asarray(slaves, np.int64), ptr.astype(np.int64), np.asarray(cols, np.int64), np.asarray(vals, float)


def shell_free_edges(conn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges used by one element only of a quadrilateral shell mesh: (edges (k, 2) in the element's node
    order, element index (k,)); degenerate edges of triangles (a repeated node) are left out."""
    conn = np.asarray(conn, np.int64)
    e = np.stack([conn, np.roll(conn, -1, axis=1)], axis=2).reshape(-1, 2)
    key = np.sort(e, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = (cnt[inv.reshape(-1)] == 1) & (e[:, 0] != e[:, 1])
    idx = np.nonzero(once)[0]
    return np.ascontiguousarray(e[idx]), idx // 4


def edge_normals(conn, edges, elem, X) -> np.ndarray:
    """Outward in-plane unit normal of each free edge: (x_q - x_p) x n_e for an edge p -> q in the node
    order of its element (counter-clockwise about the element normal n_e)."""
    p = X[np.asarray(conn, np.int64)[elem]]
    n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    t = X[edges[:, 1]] - X[edges[:, 0]]
    m = np.cross(t, n)
    return m / np.maximum(np.linalg.norm(m, axis=1), 1e-300)[:, None]


def _assemble(snodes, inv, De, facing, ok, Phi, Nm, dA, face, master_faces, nn, min_coverage):
    """Mortar sums -> CSR (the assembly of :func:`mortar_weights`, for any slave element kind)."""
    D = np.zeros(snodes.size)
    np.add.at(D, inv[facing].reshape(-1), De[facing].reshape(-1))
    fi, qi = np.nonzero(ok)
    mnodes = master_faces[face[fi, qi]]
    nloc = inv.shape[1]
    vals = Phi[fi, qi][:, :, None] * Nm[fi, qi][:, None, :] * dA[fi, qi][:, None, None]
    rows = np.broadcast_to(inv[fi][:, :, None], vals.shape).reshape(-1)
    cols = np.broadcast_to(mnodes[:, None, :], (len(fi), nloc, 4)).reshape(-1)
    vals = vals.reshape(-1)
    key = rows.astype(np.int64) * (nn + 1) + cols
    uk, kinv = np.unique(key, return_inverse=True)
    sums = np.zeros(uk.size)
    np.add.at(sums, kinv, vals)
    r = uk // (nn + 1)
    cl = uk % (nn + 1)
    tot = np.zeros(snodes.size)
    np.add.at(tot, r, sums)
    keep = (tot > 0.0) & (tot >= min_coverage * D)
    sel = keep[r] & (np.abs(sums) > 1e-14 * np.abs(D[r]))
    r, cl, sums = r[sel], cl[sel], sums[sel] / tot[r[sel]]
    kept = np.nonzero(keep)[0]
    new = -np.ones(snodes.size, np.int64)
    new[kept] = np.arange(kept.size)
    return _csr(snodes[kept], new[r], cl, sums)


def line_mortar_weights(edges, normals, master_faces, X, tol, nsub: int = 8, min_coverage: float = 0.5):
    """Dual-mortar weights of the nodes of line segments ``edges`` (k, 2) (a shell's free edges) on the
    master faces: W_sb = int Phi_s N_b ds / int N_s ds with the 1D dual basis Phi_1 = 2 N_1 - N_2,
    Phi_2 = 2 N_2 - N_1 (biorthogonal to the linear N on each segment), nsub sub-segments x 2 Gauss points.
    ``normals`` (k, 3): each segment's outward direction (only master faces opposing it count)."""
    edges = np.asarray(edges, np.int64)
    if len(edges) == 0:
        return np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0)
    g = 1.0 / np.sqrt(3.0)
    c = -1.0 + (2.0 * np.arange(nsub) + 1.0) / nsub
    h = 1.0 / nsub
    sq = np.concatenate([c - g * h, c + g * h])
    wq = np.full(sq.size, h)
    N = np.stack([0.5 * (1 - sq), 0.5 * (1 + sq)], axis=-1)  # (nq, 2)
    Phi1 = np.stack([2 * N[:, 0] - N[:, 1], 2 * N[:, 1] - N[:, 0]], axis=-1)
    xe = X[edges]  # (k, 2, 3)
    P = np.einsum("qa,kai->kqi", N, xe)
    L = np.linalg.norm(xe[:, 1] - xe[:, 0], axis=1)
    dA = 0.5 * L[:, None] * wq[None, :]
    De = np.repeat(0.5 * L[:, None], 2, axis=1)
    k, nq = P.shape[0], P.shape[1]
    Pf = np.ascontiguousarray(P.reshape(-1, 3))
    cptr, cand = _candidates(Pf, master_faces, X, tol)
    face = np.full(Pf.shape[0], -1, np.int64)
    xim = np.zeros((Pf.shape[0], 2))
    gap = np.zeros(Pf.shape[0])
    Nrm = np.ascontiguousarray(np.repeat(np.asarray(normals, float), nq, axis=0))
    _project_points(Pf, Nrm, master_faces, X, cptr, cand, tol, face, xim, gap)
    face = face.reshape(k, nq)
    ok = face >= 0
    Nm = quad_shape(xim[:, 0], xim[:, 1]).reshape(k, nq, 4)
    Phi = np.broadcast_to(Phi1[None], (k, nq, 2))
    snodes, inv = np.unique(edges.reshape(-1), return_inverse=True)
    return _assemble(snodes, inv.reshape(k, 2), De, ok.any(axis=1), ok, Phi, Nm, dA, face, master_faces,
                     X.shape[0], min_coverage)


def _merge_csr(a, b):
    """Two CSR tie lists with disjoint slaves -> one."""
    sl = np.concatenate([a[0], b[0]])
    ptr = np.concatenate([a[1], a[1][-1] + b[1][1:]]).astype(np.int64)
    return sl, ptr, np.concatenate([a[2], b[2]]), np.concatenate([a[3], b[3]])


def _drop_slaves(w, drop):
    sl, ptr, col, val = w
    keep = ~np.isin(sl, drop)
    rows = np.repeat(np.arange(len(sl)), np.diff(ptr))
    m = keep[rows]
    newr = np.cumsum(keep) - 1
    cnt = np.bincount(newr[rows[m]], minlength=int(keep.sum()))
    return sl[keep], np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64), col[m], val[m]


def shell_tie_weights(faces, side, master_faces, X, tol, method: str = "mortar"):
    """Tie weights of a shell slave surface (``faces``, per-face ``side`` +1 SPOS / -1 SNEG, as
    ``Surface`` holds them) on solid master faces: the shell faces that lie on the master, then the free
    edges that end on it, for the nodes the faces did not tie (module docstring). Returns (slaves, ptr,
    col, w, normals): ``normals`` (ns, 3) a direction per slave (the shell normal of a face-tied node, the
    edge's outward normal of an edge-tied one) for :func:`rotation_patches`."""
    faces = np.asarray(faces, np.int64)
    one = faces[side > 0] if (side > 0).any() else faces  # one orientation of each element
    if method == "mortar":
        wf = mortar_weights(faces, master_faces, X, tol)
    else:
        wf = node_weights(np.unique(one), master_faces, X, tol)
    edges, el = shell_free_edges(one)
    en = edge_normals(one, edges, el, X)
    if method == "mortar":
        we = line_mortar_weights(edges, en, master_faces, X, tol)
    else:
        en_node = np.zeros((X.shape[0], 3))
        np.add.at(en_node, edges[:, 0], en)
        np.add.at(en_node, edges[:, 1], en)
        en_ids = np.unique(edges)
        we = node_weights(en_ids, master_faces, X, tol, en_node[en_ids])
    we = _drop_slaves(we, wf[0])
    w = _merge_csr(wf, we)
    # directions for the rotation patches
    fn = np.cross(X[one[:, 2]] - X[one[:, 0]], X[one[:, 3]] - X[one[:, 1]])
    nf = np.zeros((X.shape[0], 3))
    for a in range(4):
        np.add.at(nf, one[:, a], fn)
    ne_ = np.zeros((X.shape[0], 3))
    np.add.at(ne_, edges[:, 0], en)
    np.add.at(ne_, edges[:, 1], en)
    nrm = np.where(np.isin(w[0], wf[0])[:, None], nf[w[0]], ne_[w[0]])
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
    return w + (nrm,)
