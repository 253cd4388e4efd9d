"""Graph genotypes of bodies (paper §3, Appendix 5) and their pure operators.

>>> from poem.genotype import ant_genotype, mutate
>>> import numpy as np
>>> g = ant_genotype(); g.n_parameters
25
>>> child = mutate(g, np.random.default_rng(0), m=0.01)
"""

from poem.genotype.ant import ANT_PARAMETER_NAMES, BODIES, ant_genotype, bug_genotype
from poem.genotype.io import body_id, dumps, from_dict, load, loads, named_body, save, to_dict
from poem.genotype.ops import (
    coalition_mask,
    hybrid,
    inherit,
    mutate,
    relative_change,
    sample_uniform,
)
from poem.genotype.schema import EDGE_FIELDS, NODE_FIELDS, Edge, Genotype, Node

__all__ = [
    "ANT_PARAMETER_NAMES",
    "BODIES",
    "EDGE_FIELDS",
    "NODE_FIELDS",
    "Edge",
    "Genotype",
    "Node",
    "ant_genotype",
    "body_id",
    "bug_genotype",
    "coalition_mask",
    "dumps",
    "from_dict",
    "hybrid",
    "inherit",
    "load",
    "loads",
    "mutate",
    "named_body",
    "relative_change",
    "sample_uniform",
    "save",
    "to_dict",
]
