"""Case -> interactions: the rigid bodies' facets kept in the model, rigid bodies and couplings, rigid
groups, contact pairs, general contact and ties, built on the model with key-named errors (the
tables and their name checks are :mod:`fesnow.case.interactions`; docs/contact.md)."""
from __future__ import annotations

import numpy as np

from fesnow.case.interactions import parts_of
from fesnow.contact.interactions import Interactions
from fesnow.contact.search import node_area_vectors
from fesnow.contact.pair import NodeFacePair, NodeShapePair, PairOptions
from fesnow.contact.stud_law import StudLaw
from fesnow.contact.stud_table import StudForceTable
from fesnow.contact.surface import Surface, grid_facets
from fesnow.contact.tie import Tie
from fesnow.contact.tie_rotation import rotation_patches
from fesnow.contact.tie_weights import mortar_weights, node_weights, shell_tie_weights
from fesnow.errors import CaseError, did_you_mean
from fesnow.explicit.cavity import Cavity
from fesnow.rigid.body import RigidBody

from .resolve import friction as _friction
from .rigid_groups import FacetSets, group_facets, group_from_case, keep_group_nodes

_AXES = {"x": 0, "y": 1, "z": 2}


# --- mesh side ------------------------------------------------------------------------------------
def keep_facet_nodes(case, mesh, used: np.ndarray) -> None:
    """Mark the nodes of the facets the rigid bodies use (they belong to no element)."""
    for i, rb in enumerate(case.data.get("rigid_body", [])):
        name = rb.get("facets")
        if name is None:
            continue
        if name not in mesh.facets:
            raise CaseError(f"rigid_body[{i}].facets = {name!r}: no R3D4/R3D3 element set of that name in the "
                            f"mesh{did_you_mean(name, mesh.facets)}; facet sets: {sorted(mesh.facets)}")
        used[mesh.facets[name].reshape(-1)] = True
    keep_group_nodes(case, mesh, used)  # the rigid groups' facet nodes


def model_facets(case, mesh, used: np.ndarray, new: np.ndarray):
    """(X of the model, facets by name): the kept mesh nodes, then the generated grids' nodes."""
    X = [mesh.X[used]]
    n = int(used.sum())
    facets = FacetSets()  # a dict that also carries the rigid groups' per-body facets
    for rb in case.data.get("rigid_body", []):
        if rb.get("facets") is not None:
            facets[rb["facets"]] = new[mesh.facets[rb["facets"]]]
    for rb in case.data.get("rigid_body", []):
        g = rb.get("grid")
        if g is None:
            continue
        ax = _AXES[g["normal"][1]]
        Xg, fg = grid_facets(g["origin_m"], g["size_m"], g["divisions"], ax, flip=g["normal"][0] == "-")
        X.append(Xg)
        facets[f"{rb['name']}__grid"] = fg + n
        n += len(Xg)
    group_facets(case, mesh, used, new, facets)  # [[rigid_group]]
    return np.vstack(X), facets


# --- model side -----------------------------------------------------------------------------------
class _Ctx:
    def __init__(self, case, model):
        self.case = case
        self.model = model
        self.part_blocks: dict[str, list[int]] = {}
        for i, b in enumerate(model.blocks):
            self.part_blocks.setdefault(b.part, []).append(i)
        self.part_index = {p: k for k, p in enumerate(self.part_blocks)}
        self.bodies: dict[str, object] = {}
        self.body_index: dict[str, int] = {}
        self._surf: dict[str, Surface] = {}

    def K(self, bi):
        b = self.model.blocks[bi]
        return b.law.moduli(b.params)[0]

    def part_surface(self, part: str) -> Surface:
        if part not in self._surf:
            bl = self.part_blocks[part]
            if getattr(self.model.blocks[bl[0]], "formulation", "") == "MPM":  # particles: slave nodes only
                self._surf[part] = Surface.from_particles(part, self.model.blocks[bl[0]], self.K(bl[0]),
                                                          self.part_index[part])
                return self._surf[part]
            self._surf[part] = Surface.from_blocks(part, self.model, bl, [self.K(i) for i in bl],
                                                   [self.part_index[part]] * len(bl))
        return self._surf[part]

    def mesh_surface(self, name: str) -> Surface:
        key = "surface:" + name
        if key not in self._surf:
            faces = self.model.surfaces[name]
            parts = []
            for i, b in enumerate(self.model.blocks):
                on = np.zeros(self.model.nn, bool)
                on[b.conn.reshape(-1)] = True
                if on[faces].all(axis=1).any():
                    parts.append(i)
            sub = [Surface.from_blocks(name, self.model, [i], [self.K(i)], [self.part_index[self.model.blocks[i].part]],
                                       restrict_faces=faces) for i in parts]
            sub = [s for s in sub if s.nf]
            if not sub:
                raise CaseError(f"surface {name!r}: none of its faces is an exterior face of a part")
            self._surf[key] = sub[0] if len(sub) == 1 else Surface.merge(name, sub)
        return self._surf[key]

    def body_surface(self, name: str) -> Surface | None:
        b = self.bodies[name]
        if b.facets is None or not len(b.facets):
            return None
        key = "body:" + name
        if key not in self._surf:
            self._surf[key] = Surface.from_facets(name, b.facets, self.model.X, -1 - self.body_index[name],
                                                  self.body_index[name])
        return self._surf[key]

    def surface(self, name: str, where: str, allow_body=True) -> Surface:
        if name in self.part_blocks:
            return self.part_surface(name)
        if name in self.model.surfaces:
            return self.mesh_surface(name)
        if allow_body and name in self.bodies:
            s = self.body_surface(name)
            if s is None:
                raise CaseError(f"{where} = {name!r}: rigid body {name!r} has no facets here")
            return s
        if name in getattr(self, "groups", {}):  # a rigid group's facets (rigid_groups below)
            return self.groups[name]
        pool = list(self.part_blocks) + list(self.model.surfaces) + list(self.bodies)
        raise CaseError(f"{where} = {name!r}: not a part, surface or rigid body{did_you_mean(name, pool)}; "
                        f"defined: {sorted(pool)}")


def _options(c: dict, friction_spec, where: str) -> PairOptions:
    lid, fp, desc = _friction(friction_spec, where)
    return PairOptions(rule=c["penalty"], penalty_scale=c["penalty_scale"], soft_scale=c["soft_scale"],
                       cap=c["stability_cap"], stiffness_pa_per_m=c.get("stiffness_pa_per_m", 0.0),
                       tangential_ratio=c["tangential_stiffness_ratio"], damping=c["damping"],
                       depth=c["max_penetration"], margin=c.get("search_margin_m"), friction_law=lid,
                       friction_params=fp, friction_desc=desc, distribution=c["distribution"],
                       mortar_subcells=c["mortar_subcells"], offset_edges=c["offset_edges"],
                       sudden=c["sudden_penetration"])


def build_interactions(case, model) -> Interactions:
    data = case.data
    ctx = _Ctx(case, model)
    X = model.X
    bodies = []
    for i, rb in enumerate(data.get("rigid_body", [])):
        where = f"rigid_body[{i}]"
        b = RigidBody(rb["name"], rb["reference_m"], X, mass=rb["mass_kg"], inertia=rb.get("inertia_kgm2"),
                      com_offset=(np.asarray(rb["center_of_mass_m"]) - rb["reference_m"])
                      if rb.get("center_of_mass_m") is not None else None)
        facets = []
        if rb.get("facets") is not None:
            facets.append(model.facets[rb["facets"]])
        if rb.get("grid") is not None:
            facets.append(model.facets[f"{rb['name']}__grid"])
        if facets:
            b.facets = np.concatenate(facets)
            b.add_nodes(np.unique(b.facets))
        for pn in parts_of(rb):
            for bi in ctx.part_blocks[pn]:
                b.add_nodes(np.unique(model.blocks[bi].conn))
        if rb.get("nodes") is not None:
            if rb["nodes"] not in model.node_sets:
                raise CaseError(f"{where}.nodes = {rb['nodes']!r}: no such node set"
                                f"{did_you_mean(rb['nodes'], model.node_sets)}")
            b.add_nodes(model.node_sets[rb["nodes"]])
        if rb.get("surface") is not None:
            if rb["surface"] not in model.surfaces:
                raise CaseError(f"{where}.surface = {rb['surface']!r}: no such surface"
                                f"{did_you_mean(rb['surface'], model.surfaces)}")
            b.add_nodes(np.unique(model.surfaces[rb["surface"]]))
        for sh in rb["shape"]:
            t = sh["type"]
            if t == "plane":
                b.add_shape("plane", point=sh["point_m"], normal=sh["normal"])
            elif t == "cylinder":
                b.add_shape("cylinder", center=sh["center_m"], axis=sh["axis"], radius=sh["radius_m"],
                            length=sh.get("length_m", np.inf), inside=sh["inside"])
            else:
                b.add_shape("sphere", center=sh["center_m"], radius=sh["radius_m"], inside=sh["inside"])
        bodies.append(b)
        ctx.bodies[b.name] = b
        ctx.body_index[b.name] = len(bodies) - 1
    for i, cp in enumerate(data.get("coupling", [])):
        where = f"coupling[{i}]"
        b = RigidBody(cp["name"], cp["reference_m"], X, mass=cp["mass_kg"], inertia=cp.get("inertia_kgm2"),
                      kind="coupling")
        if cp.get("nodes") is not None:
            if cp["nodes"] not in model.node_sets:
                raise CaseError(f"{where}.nodes = {cp['nodes']!r}: no such node set"
                                f"{did_you_mean(cp['nodes'], model.node_sets)}")
            b.add_nodes(model.node_sets[cp["nodes"]])
        else:
            if cp["surface"] not in model.surfaces:
                raise CaseError(f"{where}.surface = {cp['surface']!r}: no such surface"
                                f"{did_you_mean(cp['surface'], model.surfaces)}")
            b.add_nodes(np.unique(model.surfaces[cp["surface"]]))
        bodies.append(b)
        ctx.bodies[b.name] = b
        ctx.body_index[b.name] = len(bodies) - 1
    bodies += rigid_groups(ctx, data, model, len(bodies))  # [[rigid_group]]: the studs
    # every facet node must follow a body
    if model.facets:
        on = np.zeros(model.nn, bool)
        for b in bodies:
            on[b.nodes] = True
        for name, f in model.facets.items():
            if not on[f].all():
                raise CaseError(f"mesh facets {name!r}: their nodes follow no rigid body (name the set in "
                                "rigid_body.facets)")
    pairs = []
    for i, c in enumerate(data.get("contact", [])):
        made = _contact_pairs(ctx, c, c["slave"], c["master"], c.get("friction"), c["name"], f"contact[{i}]",
                              c["two_pass"])
        if c.get("moment_about"):
            for p in made:
                p.moment_body = ctx.bodies[c["moment_about"]]
        pairs += made
    gc = data.get("general_contact")
    if gc:
        override = {frozenset(p["parts"]): p["friction"] for p in gc["pair"]}
        items = gc["parts"]
        for a in range(len(items)):
            for bb in range(a + 1, len(items)):
                A, B = items[a], items[bb]
                if A in ctx.bodies and B in ctx.bodies:
                    continue  # rigid-rigid: not in general contact
                fr = override.get(frozenset((A, B)), gc.get("friction"))
                if A in ctx.bodies:
                    A, B = B, A
                pairs += _contact_pairs(ctx, gc, A, B, fr, f"gc_{A}_{B}", "general_contact",
                                        two_pass=B not in ctx.bodies)
    ties = []
    for i, t in enumerate(data.get("tie", [])):
        tie = _tie(ctx, t, f"tie[{i}]")
        if tie is not None:
            ties.append(tie)
    studs = [_stud_law(s, pairs, model, f"stud_law[{i}]") for i, s in enumerate(data.get("stud_law", []))]
    cavities = [_cavity(ctx, c, ties, f"cavity[{i}]") for i, c in enumerate(data.get("cavity", []))]
    return Interactions(bodies, pairs, ties, studs, cavities)


def _cavity(ctx, c: dict, ties: list, where: str) -> Cavity:
    """A [[cavity]]: its surfaces' faces turned into the cavity; an open one's rims follow its body (its
    nodes, or tie slaves whose masters are all its nodes: the tire's side walls clamped in the bead)."""
    m = ctx.model
    for s in c["surfaces"]:
        if s not in m.surfaces:
            raise CaseError(f"{where}.surfaces: {s!r} is not a mesh surface{did_you_mean(s, m.surfaces)}; "
                            f"mesh surfaces: {sorted(m.surfaces)}")
    faces = np.vstack([m.surfaces[s] for s in c["surfaces"]])
    if c["normals"] == "out_of_cavity":
        faces = faces[:, ::-1]
    body = ctx.bodies[c["body"]] if c.get("body") is not None else None
    try:
        cav = Cavity(c["name"], faces, m.X, body=body, axis=c["axis"], point=c.get("axis_point_m"),
                     exponent=c["exponent"], p_atm=c["p_atm_pa"])
    except ValueError as e:
        raise CaseError(f"{where}.surfaces = {c['surfaces']!r}: {e}") from None
    if body is not None and cav.rim_nodes.size:
        follow = [body.nodes]
        for t in ties:
            on = np.isin(t.col, body.nodes)
            whole = np.add.reduceat(on, t.ptr[:-1]) == np.diff(t.ptr)
            follow.append(t.slaves[whole & (np.diff(t.ptr) > 0)])
        loose = cav.rim_nodes[~np.isin(cav.rim_nodes, np.concatenate(follow))]
        if loose.size:
            raise CaseError(f"{where}.body = {c['body']!r}: {loose.size} of the {cav.rim_nodes.size} nodes on the "
                            f"rims of the opening do not follow the body (node {int(loose[0])}); the body must "
                            "carry the rims (its surface, nodes or parts, or a tie to them)")
    return cav


def _stud_law(s: dict, pairs: list, model, where: str) -> StudLaw:
    """A [[stud_law]] on its host pair's first pass (the table was checked by resolve_case)."""
    host = [p for p in pairs if p.name == s["host"]]
    if len(host) != 1 or not isinstance(host[0], NodeFacePair):
        raise CaseError(f"{where}.host = {s['host']!r}: needs a node-to-face pair of one-sided slave faces "
                        f"(solid faces, against a deformable or faceted master); got "
                        f"{[p.name for p in pairs if p.name.startswith(s['host'])]}")
    if s["nodes"] not in model.node_sets:
        raise CaseError(f"{where}.nodes = {s['nodes']!r}: no such node set{did_you_mean(s['nodes'], model.node_sets)}")
    nodes = np.unique(model.node_sets[s["nodes"]])
    out = ~np.isin(nodes, host[0].slaves)
    if out.any():
        raise CaseError(f"{where}.nodes = {s['nodes']!r}: {int(out.sum())} of its {nodes.size} nodes are not slave "
                        f"nodes of {s['host']!r} (node {int(nodes[out][0])})")
    return StudLaw(s["name"], host[0], nodes, StudForceTable.load(s["table"]), s["protrusion_m"],
                   s["density_kgm3"], s["regularization_mps"])


def rigid_groups(ctx, data, model, first_index: int) -> list:
    """[[rigid_group]] tables -> RigidGroups (fesnow.rigid.group); their facets become contact
    surfaces by the group's name (master or slave of a [[contact]] pair)."""
    out = []
    ctx.groups = {}
    for i, g in enumerate(data.get("rigid_group", [])):
        grp = group_from_case(g, i, model)
        k = first_index + len(out)
        ctx.groups[grp.name] = Surface.from_facets(grp.name, grp.facets, model.X, -1 - k, k)
        out.append(grp)
    return out


def _contact_pairs(ctx, c, slave, master, friction, name, where, two_pass):
    opts = _options(c, friction, f"{where}.friction")
    out = []
    if slave in ctx.bodies and master in ctx.bodies:
        b = ctx.bodies[master]
        if c["penalty"] != "constant":
            raise CaseError(f"{where}: rigid body {slave!r} against rigid body {master!r} needs penalty = "
                            "'constant' (no element stiffness or mass to scale from)")
    if master in ctx.bodies:
        b = ctx.bodies[master]
        # a two-sided shell slave surface gives one pair per side (Surface.sides)
        for sfx, ss in ctx.surface(slave, f"{where}.slave").sides():
            for k, sh in enumerate(b.shapes):
                out.append(NodeShapePair((name if len(b.shapes) == 1 and b.facets is None else f"{name}_{k}") + sfx,
                                         ss, b, k, opts))
            ms = ctx.body_surface(master)
            if ms is not None:
                out.append(NodeFacePair((name if not b.shapes else f"{name}_facets") + sfx, ss, ms, opts))
        if not out:
            raise CaseError(f"{where}.master = {master!r}: rigid body without facets or shapes")
        return out
    ss = ctx.surface(slave, f"{where}.slave")
    ms = ctx.surface(master, f"{where}.master", allow_body=False)
    for key, srf in (("master", ms), ("two_pass", ss if two_pass else None)):
        if srf is not None and not srf.nf and srf.nodes is not None and srf.nodes.size:
            raise CaseError(f"{where}.{key}: {srf.name!r} has no faces (material points are slave nodes only); "
                            "make the particle part the slave of a one-pass pair")
    for sfx, side in ss.sides():
        out.append(NodeFacePair(name + sfx, side, ms, opts))
    if two_pass:
        if slave in ctx.bodies:
            raise CaseError(f"{where}.two_pass: a rigid body's facets cannot be the master of a second pass")
        for sfx, side in ms.sides():
            out.append(NodeFacePair(f"{name}_pass2" + sfx, side, ss, opts))
    return out


def _area_vectors(surf: Surface, X) -> np.ndarray:
    loc = np.searchsorted(surf.nodes, surf.faces)
    av = np.zeros((surf.nodes.size, 3))
    node_area_vectors(surf.faces, loc, X, np.zeros_like(X), av, np.zeros((surf.nf, 3)))
    return av


def _tie(ctx, t, where):
    model = ctx.model
    master = t["master"]
    slave_s = ctx.surface(t["slave"], f"{where}.slave", allow_body=False)
    if master in ctx.bodies:
        b = ctx.bodies[master]
        ms = ctx.body_surface(master)
        if ms is None:
            raise CaseError(f"{where}.master = {master!r}: rigid body without facets")
        tol = t.get("tolerance_m") or 0.05 * float(np.sqrt(ms.area0).mean())
        sl, ptr, col, w = node_weights(slave_s.nodes, ms.faces, model.X, tol, _area_vectors(slave_s, model.X))
        b.add_nodes(sl)  # nodes tied to a rigid surface move with the body
        return None
    ms = ctx.surface(master, f"{where}.master", allow_body=False)
    tol = t.get("tolerance_m") or 0.05 * float(np.sqrt(ms.area0).mean())
    shell_slave = slave_s.side is not None and bool((slave_s.side != 0).any())
    nrm = None
    if shell_slave:  # shell faces on the master, then free edges ending on it (tie_weights.shell_tie_weights)
        sl, ptr, col, w, nrm = shell_tie_weights(slave_s.faces, slave_s.side, ms.faces, model.X, tol, t["method"])
    elif t["method"] == "mortar":
        sl, ptr, col, w = mortar_weights(slave_s.faces, ms.faces, model.X, tol)
    else:
        sl, ptr, col, w = node_weights(slave_s.nodes, ms.faces, model.X, tol, _area_vectors(slave_s, model.X))
    # a slave node shared with the master mesh (same node) is already tied
    shared = np.isin(sl, ms.nodes)
    if shared.any():
        keep = ~shared
        rows = np.repeat(np.arange(len(sl)), np.diff(ptr))
        m = keep[rows]
        newr = np.cumsum(keep) - 1
        cnt = np.bincount(newr[rows[m]], minlength=int(keep.sum()))
        ptr = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
        sl, col, w = sl[keep], col[m], w[m]
        nrm = None if nrm is None else nrm[keep]
    if len(sl) == 0:
        raise CaseError(f"{where}: no slave node of {t['slave']!r} lies within tolerance_m = {tol:.3g} m of "
                        f"{master!r}")
    tie = Tie(t["name"], sl, ptr, col, w)
    try:
        tie.check()
        _tie_rotations(ctx, t, where, tie, ms, tol, nrm)
    except ValueError as e:
        raise CaseError(f"{where}: {e}") from None
    return tie


def _tie_rotations(ctx, t, where, tie, ms, tol, nrm) -> None:
    """The rotational part of a tie whose slaves are shell nodes (``rotations``, docs/contact.md)."""
    model = ctx.model
    reg = next((b.registry for b in model.blocks if getattr(b, "registry", None) is not None), None)
    rot = t.get("rotations")
    if reg is None:
        if rot:
            raise CaseError(f"{where}.rotations = true: no slave node of {t['slave']!r} has rotational dofs")
        return
    on = np.isin(tie.slaves, reg.nodes)
    master_rot = bool(np.isin(ms.nodes, reg.nodes).any())
    if rot is None:
        rot = bool(on.any()) and not master_rot
    if not rot:
        return
    if not on.any():
        raise CaseError(f"{where}.rotations = true: no slave node of {t['slave']!r} has rotational dofs")
    if master_rot:
        raise CaseError(f"{where}.rotations = true: the master {t['master']!r} has shell nodes; a rotational tie "
                        "needs a master without rotational dofs (solid faces)")
    pptr, pcol = rotation_patches(tie.slaves[on], ms.faces, model.X, tol, None if nrm is None else nrm[on])
    tie.set_rotations(tie.slaves[on], pptr, pcol)
