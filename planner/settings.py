"""Evaluation settings: one (tau, lambda, footprint scale, outcome horizon) point of the study's grid.

All settings are evaluated from stored forecasts; none needs retraining or new inference. The joint
arm always uses the learned pairing (lambda = 0); the control arm uses the setting's coupling lambda,
so lambda = 1 is the product control and lambda = 0 reproduces the joint forecast exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

GRID_LAMBDAS = (0.0, 0.25, 0.5, 0.75, 1.0)
GRID_TAUS_M = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
MATCHING_TAUS_M = (
    (0.05, 0.10, 0.25, 0.50, 1.0, 1.5)
    + tuple(2.0 + 0.25 * k for k in range(11))  # 2.0 .. 4.5 in 0.25 m steps
    + (5.0, 5.5, 6.0, 7.0, 8.0)
)
FOOTPRINT_SCALES = (0.8, 1.0, 1.2)
OUTCOME_HORIZONS_S = (2.0, 4.0, 6.0)
REPORTED_TAUS_M = (1.0, 4.0)
BASE_FOOTPRINT_SCALE = 1.0
BASE_HORIZON_S = 6.0


class SettingKind(str, Enum):  # noqa: UP042 - keep str mixin: StrEnum would change str(x)/equality semantics
    """Which analysis a setting belongs to."""

    GRID = "grid"
    MATCHING = "matching"
    FOOTPRINT = "footprint"
    HORIZON = "horizon"


@dataclass(frozen=True)
class Setting:
    """One evaluated point; `horizon_s` truncates only the recorded-outcome collision/clearance terms."""

    setting_id: str
    tau_m: float
    coupling_lambda: float
    footprint_scale: float
    horizon_s: float
    kind: SettingKind

    def __post_init__(self) -> None:
        if not self.tau_m > 0:
            raise ValueError(f"setting {self.setting_id}: tau_m must be > 0, got {self.tau_m}")
        if not 0.0 <= self.coupling_lambda <= 1.0:
            raise ValueError(f"setting {self.setting_id}: coupling_lambda must lie in [0, 1]")


def make_setting_id(tau_m: float, coupling_lambda: float, footprint_scale: float, horizon_s: float) -> str:
    """Readable, stable id, e.g. 'tau1-lam1-fp1-h6'."""
    return f"tau{tau_m:g}-lam{coupling_lambda:g}-fp{footprint_scale:g}-h{horizon_s:g}"


def _setting(tau: float, lam: float, scale: float, horizon: float, kind: SettingKind) -> Setting:
    return Setting(make_setting_id(tau, lam, scale, horizon), tau, lam, scale, horizon, kind)


def study_settings() -> tuple[Setting, ...]:
    """The whole grid of the paper, each point once, in a fixed order.

    - grid: lambda in GRID_LAMBDAS x tau in GRID_TAUS_M (unit footprint, 6 s);
    - matching: lambda = 1 at every matching tau not already in the grid (the joint arm of a setting
      is lambda-independent, so this gives both arms at every matching tau);
    - footprint: scales 0.8 and 1.2 at tau = 1, lambda = 1;
    - horizon: outcome horizons 2 and 4 s at tau = 1, lambda = 1 (selections fixed at 6 s).
    """
    out: dict[str, Setting] = {}
    for tau in GRID_TAUS_M:
        for lam in GRID_LAMBDAS:
            s = _setting(tau, lam, BASE_FOOTPRINT_SCALE, BASE_HORIZON_S, SettingKind.GRID)
            out[s.setting_id] = s
    for tau in MATCHING_TAUS_M:
        s = _setting(tau, 1.0, BASE_FOOTPRINT_SCALE, BASE_HORIZON_S, SettingKind.MATCHING)
        out.setdefault(s.setting_id, s)
    for scale in FOOTPRINT_SCALES:
        s = _setting(1.0, 1.0, scale, BASE_HORIZON_S, SettingKind.FOOTPRINT)
        out.setdefault(s.setting_id, s)
    for horizon in OUTCOME_HORIZONS_S:
        s = _setting(1.0, 1.0, BASE_FOOTPRINT_SCALE, horizon, SettingKind.HORIZON)
        out.setdefault(s.setting_id, s)
    return tuple(out.values())
