"""Stand-in forecasts for the paper-size benchmark: derived from each scene's recorded future, no training.

A benchmark warehouse of 12 runs x 1,700 scenarios needs forecasts whose shape, spread and
per-run variation resemble trained ones, but not hours of training. Each (run, scenario) gets six
scene modes, deterministic in the pair (a BLAKE2 seed of both ids):

- mode 0 is constant velocity for every agent (the control's fixed pair, as in trained runs);
- modes 1-5 are the recorded future (constant velocity where it is not recorded) plus a scene-wide
  manoeuvre shared by every agent of the world (braking, speeding up, drifting left or right), so
  the AV's and the traffic's modes are coupled through the world as in a joint forecast;
- every agent and mode also carries a random velocity error that grows linearly in time, smaller
  for the larger training size (`noise_scale`), and the six probabilities are a Dirichlet draw.

These forecasts exercise the warehouse, the planner records and the analysis at the paper's row
counts; their statistics are not a finding of anything.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from records.forecast import N_MODES, JointForecast
from records.scenario import CURRENT_STEP, N_FUTURE_STEPS, STEP_S, Scenario

# Scene-wide manoeuvre of modes 0..5: (longitudinal acceleration m/s^2, lateral drift m/s).
MODE_MANOEUVRES = np.array(
    [(0.0, 0.0), (0.0, 0.0), (-1.5, 0.0), (1.0, 0.0), (-0.5, 0.6), (0.5, -0.6)], dtype=np.float64
)
DIRICHLET_ALPHA = np.array([1.0, 3.0, 2.0, 1.5, 1.5, 1.0])
VELOCITY_ERROR_MPS = 0.5  # per-agent, per-mode velocity error at the 1,000-scene training size


def noise_scale(train_size: int) -> float:
    """Smaller errors for larger training sets: (1,000 / n)^0.3 (0.62 at 5,000)."""
    return float((1000.0 / max(1, train_size)) ** 0.3)


def _rng(run_id: str, scenario_id: str) -> np.random.Generator:
    digest = hashlib.blake2b(f"scale:{run_id}:{scenario_id}".encode(), digest_size=8).digest()
    return np.random.default_rng(int.from_bytes(digest, "little"))


def synthetic_forecast(sc: Scenario, run_id: str, train_size: int) -> JointForecast:
    """The run's six AV-frame scene modes of `sc` (see the module docstring)."""
    rng = _rng(run_id, sc.scenario_id)
    t = (np.arange(1, N_FUTURE_STEPS + 1) * STEP_S)[None, :, None]  # (1, F, 1)
    p0 = sc.history_xy_m[:, CURRENT_STEP][:, None, :]  # (N, 1, 2)
    v = sc.history_velocity_mps[:, CURRENT_STEP][:, None, :]
    h = sc.history_heading_rad[:, CURRENT_STEP]
    forward = np.stack([np.cos(h), np.sin(h)], axis=-1)[:, None, :]  # (N, 1, 2)
    left = np.stack([-np.sin(h), np.cos(h)], axis=-1)[:, None, :]
    cv = p0 + v * t  # (N, F, 2)
    truth = np.where(sc.future_valid[..., None], sc.future_xy_m, cv)
    n = sc.n_agents
    strength = 1.0 + 0.3 * rng.standard_normal((N_MODES, n, 1, 1))  # each agent follows the world's manoeuvre
    accel, drift = MODE_MANOEUVRES[:, 0, None, None, None], MODE_MANOEUVRES[:, 1, None, None, None]
    manoeuvre = strength * (accel * 0.5 * t**2 * forward + drift * t * left)  # (K, N, F, 2)
    error = VELOCITY_ERROR_MPS * noise_scale(train_size) * rng.standard_normal((N_MODES, n, 1, 2)) * t
    modes = truth[None] + manoeuvre + error
    modes[0] = cv  # constant velocity, the fixed pair
    probs = rng.dirichlet(DIRICHLET_ALPHA)
    return JointForecast(
        av_xy_m=np.ascontiguousarray(modes[:, 0]),
        traffic_xy_m=np.ascontiguousarray(modes[:, 1:]),
        probs=probs,
    )


def synthetic_forecasts(
    scenarios: Sequence[Scenario], run_id: str, train_size: int
) -> dict[str, JointForecast]:
    """`synthetic_forecast` of every scenario, by scenario id."""
    return {sc.scenario_id: synthetic_forecast(sc, run_id, train_size) for sc in scenarios}
