"""Pure genotype operators (paper §7.1, Algorithms 2 and 4). Every random call takes a Generator."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from poem.genotype.schema import Genotype


def sample_uniform(reference: Genotype, rng: np.random.Generator) -> Genotype:
    """A genotype with every mutable parameter drawn from U(lower, upper) (paper §7.1).

    Parameters with bounds [0, 0] stay 0.
    """
    lo, hi = reference.bounds
    return reference.from_vector(rng.uniform(lo, hi), clip=True)


def mutate(genotype: Genotype, rng: np.random.Generator, m: float = 0.01) -> Genotype:
    """Algorithm 4: multiply each mutable parameter by U(1−m, 1+m), then clip to its bounds.

    A parameter whose value is 0 stays 0 (multiplicative mutation), as in the paper.
    """
    if not (np.isfinite(m) and 0.0 <= m < 1.0):
        raise ValueError(f"mutation level m must be in [0, 1), got {m!r}")
    v = genotype.to_vector()
    factors = rng.uniform(1.0 - m, 1.0 + m, size=v.shape)
    return genotype.from_vector(v * factors, clip=True)


def inherit(recipient: Genotype, donor: Genotype) -> Genotype:
    """Algorithm 2 for the body: the recipient takes all of the donor's body parameters.

    The two must share a graph; the recipient's reference (bounds) is kept, so a donor outside
    the recipient's bounds is an error rather than a silent widening of the caps.
    """
    if not recipient.same_graph(donor):
        raise ValueError("inherit: donor and recipient genotypes have different graphs")
    return recipient.from_vector(donor.to_vector())


def hybrid(original: Genotype, evolved: Genotype, take: Iterable[str] | np.ndarray) -> Genotype:
    """The body b(S) of paper §3.2: parameters in S from ``evolved``, the rest from ``original``.

    ``take`` is either an iterable of dotted parameter names or a boolean mask of length
    n_parameters (the Shapley analysis passes coalition rows).
    """
    if not original.same_graph(evolved):
        raise ValueError("hybrid: original and evolved genotypes have different graphs")
    mask = coalition_mask(original, take)
    v = np.where(mask, evolved.to_vector(), original.to_vector())
    return original.from_vector(v)


def coalition_mask(genotype: Genotype, take: Iterable[str] | np.ndarray) -> np.ndarray:
    """A boolean mask (n_parameters,) from parameter names or from a mask (validated)."""
    if isinstance(take, np.ndarray) and take.dtype == bool:
        if take.shape != (genotype.n_parameters,):
            raise ValueError(
                f"coalition mask has shape {take.shape}, expected ({genotype.n_parameters},)"
            )
        return take.copy()
    mask = np.zeros(genotype.n_parameters, dtype=bool)
    for name in take:
        mask[genotype.index(str(name))] = True
    return mask


def relative_change(genotype: Genotype, reference: Genotype | None = None) -> np.ndarray:
    """(value − reference) / |reference| per parameter; 0 where the reference value is 0."""
    ref = genotype.reference if reference is None else reference.to_vector()
    v = genotype.to_vector()
    denom = np.where(ref == 0, 1.0, np.abs(ref))
    return np.where(ref == 0, 0.0, (v - ref) / denom)
