"""Benchmarks behind ``fesnow bench``: time whole explicit steps (element forces, hourglass, bulk
viscosity, scatter, time step, nodal update) on a block of elements; median of repeats after a
warm-up. Not a test: it prints figures."""
from __future__ import annotations

import resource
import time

import numpy as np


def _cube_divisions(n: int) -> tuple[int, int, int]:
    k = max(1, round(n ** (1.0 / 3.0)))
    nz = k
    ny = k
    nx = max(1, round(n / (ny * nz)))
    return nx, ny, nz


def hex_block_solver(n_elements: int, law_name: str = "neo_hookean", params=None, formulation="C3D8R"):
    """A solver on a box of about n_elements hexahedra (5 mm) with a compressive velocity field."""
    from fesnow.explicit.solver import Solver
    from fesnow.materials.registry import get_law
    from fesnow.meshing.box import box_mesh
    from fesnow.model import ElementBlock, Model
    nx, ny, nz = _cube_divisions(n_elements)
    h = 0.005
    X, conn, sets, _ = box_mesh((nx * h, ny * h, nz * h), (nx, ny, nz))
    law = get_law(law_name)
    p = law.resolve(params or {"preset": "tread"})
    model = Model(X, [ElementBlock("bench", "bench", formulation, conn, law, p, law.pack(p))], sets)
    model.prepare()
    solver = Solver(model)
    solver.set_drive(bcs=[(sets["zmin"], 2, "fixed", 0.0, 0)])
    compressive_field(solver, X)  # every element deforms
    return solver


def compressive_field(solver, X):
    """A smooth compressive velocity on the nodes at X (points stay plastic in the cap law)."""
    zr = X[:, 2] / max(X[:, 2].max(), 1e-12)
    solver.state.v[:, 2] = -0.5 * zr
    solver.state.v[:, 0] = 0.05 * np.sin(7.0 * X[:, 1] / max(X[:, 1].max(), 1e-12))


def time_steps(solver, steps: int, repeats: int) -> dict:
    ne = sum(b.ne for b in solver.model.blocks)
    for _ in range(3):  # warm-up (compilation, caches)
        solver.step()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step()
        times.append(time.perf_counter() - t0)
    t = float(np.median(times))
    return {"ns_per_element_cycle": t / (steps * ne) * 1e9, "steps_per_s": steps / t, "elements": ne,
            "nodes": solver.model.nn, "steps": steps, "repeats": repeats,
            "bytes_per_element": solver.model.nbytes() / ne,
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "min_ns_per_element_cycle": min(times) / (steps * ne) * 1e9}


def shell_block_solver(n_elements: int):
    """A solver on a tire-belt-like band of about n_elements S4R shells (radius 0.35 m, width 0.18 m,
    h 2 mm, Mooney-Rivlin belt rubber, 5 Gauss points, the three belt rebar layers of thesis Table 3.3
    at 90, +40, -40 deg from the circumferential direction) with an ovalizing velocity field."""
    from fesnow.elements import rebar as rb
    from fesnow.elements.shell4 import ShellBlock, ShellSection
    from fesnow.explicit.solver import Solver
    from fesnow.materials.registry import get_law
    from fesnow.meshing.shells import cylinder
    from fesnow.model import Hourglass, Model
    r, w = 0.35, 0.18
    nz = max(1, round(np.sqrt(n_elements * w / (2 * np.pi * r))))
    nt = max(3, round(n_elements / nz))
    X, conn, sets = cylinder(r, w, nt, nz, 360.0)
    law = get_law("mooney_rivlin")
    p = law.resolve({"preset": "belt"})
    sec = ShellSection(0.002, 5, "gauss", 0.0, 5.0 / 6.0, rb.FrameRule("cylindrical", axis=(0.0, 0.0, 1.0)),
                       tuple(rb.thesis_layers("belt")))
    model = Model(X, [ShellBlock("bench", "bench", conn, law, p, law.pack(p), sec, Hourglass())], sets)
    model.prepare()
    solver = Solver(model)
    th = np.arctan2(X[:, 1], X[:, 0])
    er = np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])
    solver.state.v[:] = 0.5 * np.cos(2.0 * th)[:, None] * er
    solver.state.v[:, 2] = 0.05 * np.sin(3.0 * th)
    return solver


def run_bench(what: str, args) -> dict:
    import numba
    threads = int(getattr(args, "bench_threads", 1) or 1)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    if what == "contact":  # rubber block sliding on a rigid road (fesnow.bench.contact)
        from fesnow.bench.contact import run_contact_bench
        return run_contact_bench(args)
    if what == "mpm":  # material points of the cap snow (fesnow.bench.mpm)
        from fesnow.bench.mpm import run_mpm_bench
        out = run_mpm_bench(args)
        out["threads"] = numba.get_num_threads()
        return out
    if what == "hex8":
        solver = hex_block_solver(args.elements, law_name="neo_hookean", formulation=args.formulation)
        law = "neo_hookean"
    elif what == "shell":  # S4R with three rebar layers (fesnow.elements.shell4)
        solver = shell_block_solver(args.elements)
        law = "mooney_rivlin"
    elif what == "snow":
        # the cap law under continued compaction: the compressive velocity keeps most points plastic
        solver = hex_block_solver(args.elements, law_name="drucker_prager_cap",
                                  params={"preset": "thesis_fresh_snow"}, formulation=args.formulation)
        law = "drucker_prager_cap"
    else:
        raise ValueError(f"unknown benchmark {what!r}")
    out = time_steps(solver, args.steps, args.repeats)
    if what == "snow":
        h = solver.state.blocks[0]["hist"][solver.state.buf]
        k = solver.model.blocks[0].law.history.index("active_surface")
        out["plastic_fraction"] = float((h[:, :, k] > 0).mean())
    out.update({"benchmark": what, "threads": numba.get_num_threads(), "law": law,
                "formulation": "S4R" if what == "shell" else getattr(args, "formulation", "C3D8R")})
    if what == "shell":
        out["rebar_layers"] = solver.model.blocks[0].nlayers
    return out
