"""Sim-to-real gap diagnosis (docs/gap.md): where a simulation departs from measurements, which
effect causes it, and how far the gap shrinks once that effect is added.

Modules: ``data`` (the measured-data CSV format), ``export`` (fesnow runs in that format), ``model``
(the case's [gap] table, runs through the sweep runner, cached), ``regions`` and ``metrics`` (pure: where,
the area metric, significance), ``attribution`` (pure: fits and evidence of the candidates), ``diagnose``
(the orchestration of `fesnow gap`), ``report`` (report.html).
"""
