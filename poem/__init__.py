"""poem: Policy Optimization while Evolving Morphology (Gupta-style body/controller co-evolution).

Implements "The Body Is Not a Given: Joint Agent Policy Learning and Morphology Evolution".
"""

__version__ = "0.11.0"
