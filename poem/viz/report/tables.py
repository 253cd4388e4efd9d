"""What the report shows of the typed analysis results, as rows: the evaluation's match-ups,
the Shapley bars and facts, the ablation orders."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from poem.analysis.ablation import AblationResult
    from poem.analysis.body_game import ShapleyAnalysis
    from poem.analysis.evaluate import RunEvaluation

ABLATION_LABELS = {
    "shapley_descending": "Shapley value, highest first",
    "shapley_ascending": "Shapley value, lowest first",
    "magnitude": "largest change first",
}
"""Legend labels of the orders of :mod:`poem.analysis.ablation`."""


@dataclass(frozen=True)
class MatchupRow:
    """One evaluation match-up as the report shows it: X vs Y, counts from X's side, the
    win rate (draws ½) and its interval; ``mean_length`` None and ``reasons`` empty where the
    evaluation does not hold them (the pooled population test)."""

    key: str
    label: str
    wins: int
    draws: int
    losses: int
    n_matches: int
    win_rate: float
    ci_low: float
    ci_high: float
    mean_length: float | None
    reasons: str


def _reasons_text(reasons: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in reasons.items())


def matchup_rows(ev: RunEvaluation) -> list[MatchupRow]:
    """The head-to-heads of an evaluation and its pooled population transplant test, each
    match-up once (``transplant_vs_all_fixed`` repeats ``transplant_vs_fixed``'s), labels
    unique."""
    found = [
        ("evolved_vs_fixed", ev.evolved_vs_fixed),
        ("transplant_vs_fixed", ev.transplant_vs_fixed),
    ]
    found += [("transplant_vs_all_fixed", h) for h in ev.transplant_vs_all_fixed]
    rows: list[MatchupRow] = []
    seen: set[str] = set()

    def add(key: str, label: str, **kw: Any) -> None:
        while label in seen:  # plot_win_rates keys by label
            label += " "
        seen.add(label)
        rows.append(MatchupRow(key=key, label=label, **kw))

    for key, h in found:
        label = f"{h.x.label} vs {h.y.label}" if h.x.label and h.y.label else key.replace("_", " ")
        if key == "transplant_vs_all_fixed" and label in seen:
            continue  # the same match-up as transplant_vs_fixed (the top body-fixed agent)
        add(
            key,
            label,
            wins=h.wins,
            draws=h.draws,
            losses=h.losses,
            n_matches=h.n_matches,
            win_rate=h.win_rate,
            ci_low=h.ci_low,
            ci_high=h.ci_high,
            mean_length=h.mean_length,
            reasons=_reasons_text(h.reasons),
        )
    p = ev.transplant_vs_population  # the paper's transplant test, pooled over every pair
    add(
        "transplant_vs_population",
        f"{len(p.controllers)} body-improving controllers in the original body vs "
        f"{len(p.opponents)} body-fixed agents (pooled, {p.matches_per_pair} matches per pair)",
        wins=p.wins,
        draws=p.draws,
        losses=p.losses,
        n_matches=p.n_matches,
        win_rate=p.win_rate,
        ci_low=p.ci_low,
        ci_high=p.ci_high,
        mean_length=None,
        reasons=_reasons_text(p.reasons),
    )
    return rows


@dataclass(frozen=True)
class ShapleyBars:
    """What the Shapley figure and table draw of a :class:`ShapleyAnalysis`: the values, the
    standard errors (None when none is finite; 0 where unknown), the 95% intervals (±inf where
    unbounded), the unchanged parameters, and how many parameters have no finite standard
    error (``unknown_stderr``) and, of the changed ones, no finite interval either
    (``no_bar``)."""

    names: tuple[str, ...]
    values: np.ndarray
    stderr: np.ndarray | None
    ci_low: np.ndarray
    ci_high: np.ndarray
    unchanged: np.ndarray
    unknown_stderr: int
    no_bar: int

    @classmethod
    def of(cls, sh: ShapleyAnalysis) -> ShapleyBars:
        bad = ~np.isfinite(sh.stderr)  # an infinite stderr (one sample) cannot be drawn
        ci_ok = np.isfinite(sh.ci_low) & np.isfinite(sh.ci_high)
        unchanged = sh.unchanged
        return cls(
            names=sh.names,
            values=np.nan_to_num(sh.values, nan=0.0),
            stderr=None if bad.all() else np.where(bad, 0.0, sh.stderr),
            ci_low=sh.ci_low,
            ci_high=sh.ci_high,
            unchanged=unchanged,
            unknown_stderr=int(bad.sum()),
            no_bar=int((bad & ~ci_ok & ~unchanged).sum()),
        )

    def order(self) -> np.ndarray:
        """As in the figure: changed parameters by descending value, then the unchanged."""
        same = self.unchanged
        return np.concatenate(
            [
                np.flatnonzero(~same)[np.argsort(-self.values[~same], kind="stable")],
                np.flatnonzero(same),
            ]
        )


def shapley_facts(sh: ShapleyAnalysis) -> list[tuple[str, Any]]:
    """The scalars of a Shapley analysis shown beside its figure, as (label, value)."""
    st = sh.settings
    r = sh.result
    return [
        ("agent", st["agent"]),
        ("baseline", st["baseline"]),
        ("method", st["method"]),
        ("n_evaluations", r.n_evaluations),
        ("n_samples", r.n_samples),
        ("episodes", st["episodes"]),
        ("value_empty", r.value_empty),
        ("value_full", r.value_full),
        ("noise_std", sh.noise_std),
    ]


def ablation_orders(ab: AblationResult) -> list[tuple[str, list[str]]]:
    """(legend label, parameters in the order applied) of each ablation curve."""
    return [(ABLATION_LABELS.get(k, k), list(c.order)) for k, c in ab.curves.items()]


# ------------------------------------------------------------------------------ the builder
