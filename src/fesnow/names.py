"""Names that the case files and the solver share: dofs, element formulations, hourglass kinds,
amplitude kinds, analytic surface kinds. numba-free, so the case layer can check names without
loading a kernel (docs/architecture.md)."""
from __future__ import annotations

DOFS = ("x", "y", "z")  #: translational dofs of [[stage.bc]] and [[stage.load]]
ROT_DOFS = ("rx", "ry", "rz")  #: rotational dofs of shell nodes (docs/shells.md)
RIGID_DOFS = DOFS + ROT_DOFS  #: the six dofs of a rigid body's reference node (docs/contact.md)
DOF_INDEX = {d: i for i, d in enumerate(RIGID_DOFS)}

FORMULATIONS = ("C3D8R", "C3D8")  #: one-point + hourglass control; fully integrated, mean-dilatation F-bar
HOURGLASS_KINDS = ("stiffness", "viscous", "combined", "none")
SHELL_FORMULATIONS = ("S4R",)  #: reduced-integration 4-node shell (docs/shells.md)
MPM_FORMULATIONS = ("MPM",)  #: material points over a background grid, seeded from hexahedra (docs/mpm.md)
MPM_FACES = ("x-", "x+", "y-", "y+", "z-", "z+")  #: the faces of an MPM part's grid box
MPM_WALLS = ("free", "slip", "stick")  #: kinds of grid wall on them
SHELL_HOURGLASS_KINDS = ("stiffness", "none")
#: laws a shell section can use (the rubber laws with their Prony twins, materials/hyperelastic_prony.py)
SHELL_LAWS = ("linear_elastic", "neo_hookean", "mooney_rivlin", "yeoh", "neo_hookean_prony", "mooney_rivlin_prony",
              "yeoh_prony")

FRAME_RULES = ("cylindrical", "global", "element")  #: material direction 1 of a shell section

AMPLITUDE_KINDS = ("constant", "ramp", "smooth_step", "table")  #: fesnow.explicit.amplitudes

#: analytic surfaces of a rigid body (id in the contact kernels)
SHAPE_PLANE, SHAPE_CYLINDER, SHAPE_SPHERE = 0, 1, 2
SHAPES = {"plane": SHAPE_PLANE, "cylinder": SHAPE_CYLINDER, "sphere": SHAPE_SPHERE}
