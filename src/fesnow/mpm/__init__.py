"""Material-point snow: particles seeded from a hexahedral part, a background grid, MLS-MPM/APIC kernels
(docs/mpm.md). The particles are nodes of the model; ``block.ParticleBlock`` gives them their internal
forces through the grid."""
