"""Structural analysis of the truck model (spec §4.4) with the Fault Diagnosis Toolbox.

The structural model is data (``bench/data/structure.toml``): relations, unknowns,
faults, known signals, each system's sensors and each implemented test's relations.
``model`` turns it into a ``faultdiagnosistoolbox.DiagnosisModel``; ``analysis`` asks
the toolbox for MSOs, detectability, isolability, sensor placement and the structural
signature of every implemented test, and checks them against the ECU's decision
structure; ``report`` prints and plots. The toolbox is imported only in this package,
and only when a model is built: the ECU's run-time modules never need it.
"""

from bench.structure.data import StructureError, StructureSpec, load_structure

__all__ = ["StructureError", "StructureSpec", "load_structure"]
