"""``fesnow bench mpm``: whole explicit steps of a block of material points of the thesis snow (cap law)
in a slip-walled box, compacted by a velocity field that keeps most points plastic; figures per
particle-step and, measured in the same process, the cap hexahedron's per element-cycle on a mesh of the
same number of points, for the ratio of docs/verification.md (aim: at most 2)."""
from __future__ import annotations

import numpy as np


def particle_block_solver(n_particles: int):
    """A solver on about n_particles material points (2 x 2 x 2 per 5 mm cell) of the thesis snow."""
    from fesnow.bench import _cube_divisions, compressive_field
    from fesnow.explicit.solver import Solver
    from fesnow.materials.registry import get_law
    from fesnow.meshing.box import box_mesh
    from fesnow.model import Model
    from fesnow.mpm.block import ParticleBlock
    from fesnow.mpm.seed import make_grid, seed_hexahedra
    h = 0.005
    nx, ny, nz = _cube_divisions(max(1, n_particles // 8))
    X, conn, _, _ = box_mesh((nx * h, ny * h, nz * h), (nx, ny, nz))
    law = get_law("drucker_prager_cap")
    p = law.resolve({"preset": "thesis_fresh_snow"})
    walls = {"x-": "slip", "x+": "slip", "y-": "slip", "y+": "slip", "z-": "stick"}
    grid = make_grid(X.min(axis=0), X.max(axis=0), h, walls, 4 * h)
    xp, V0 = seed_hexahedra(X, conn, grid.h, 2)
    blk = ParticleBlock("bench", "bench", np.arange(len(xp))[:, None], law, p, law.pack(p), V0, grid)
    model = Model(xp, [blk], {})
    model.prepare()
    solver = Solver(model)
    compressive_field(solver, xp)
    return solver


def run_mpm_bench(args) -> dict:
    from fesnow.bench import hex_block_solver, time_steps
    solver = particle_block_solver(args.elements)
    out = time_steps(solver, args.steps, args.repeats)
    h = solver.state.blocks[0]["hist"][solver.state.buf]
    k = solver.model.blocks[0].law.history.index("active_surface")
    n = solver.model.blocks[0].ne
    res = {"benchmark": "mpm", "law": "drucker_prager_cap", "particles": n, "elements": n,
           "ns_per_particle_step": out["ns_per_element_cycle"], "ns_per_element_cycle": out["ns_per_element_cycle"], "steps_per_s": out["steps_per_s"],
           "min_ns_per_particle_step": out["min_ns_per_element_cycle"], "grid_nodes": solver.model.blocks[0].grid.n_nodes,
           "plastic_fraction": float((h[:, :, k] > 0).mean()), "peak_rss_mib": out["peak_rss_mib"],
           "bytes_per_particle": out["bytes_per_element"], "bytes_per_element": out["bytes_per_element"], "steps": out["steps"], "repeats": out["repeats"]}
    hexs = hex_block_solver(n, law_name="drucker_prager_cap", params={"preset": "thesis_fresh_snow"})
    ho = time_steps(hexs, args.steps, args.repeats)
    res["cap_hex_ns_per_element_cycle"] = ho["ns_per_element_cycle"]
    res["ratio_to_cap_hex"] = res["ns_per_particle_step"] / ho["ns_per_element_cycle"]
    return res
