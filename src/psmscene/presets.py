"""Likelihood presets for what the interpretation is for (paper II-G, discussion of Fig. 4-6).

The paper notes that the likelihood's parameters express the user's purpose: "if the
purpose of exploration and mapping is to determine free-space for safe navigation, then
one set of parameter values might be preferred, while if the purpose is to create an
architectural CAD model of the environment, a different set of values may be preferable."

* ``navigation``: free space matters, exact wall placement less. A wider accuracy Gaussian
  (sigma 0.3 m) and a wider explanation threshold (epsilon 0.15 m) tolerate walls that are
  a little off, and a stronger simplicity decay (gamma 0.6) prefers fewer walls: small
  wall-like objects near walls are absorbed rather than modelled.
* ``architecture``: precise walls. A narrow accuracy Gaussian (sigma 0.1 m), a tight
  threshold (epsilon 0.06 m) and a weak simplicity decay (gamma 0.1) let the filter keep
  more, exactly placed walls (recesses, pillars faced by walls).

The default (no preset) is the paper's setting: sigma^2 0.04, epsilon 0.1 m, gamma 0.3.
"""

from __future__ import annotations

from psmscene.config import Config
from psmscene.errors import ConfigError

PRESETS: dict[str, dict[str, float]] = {
    "navigation": {"sigma2": 0.09, "epsilon": 0.15, "gamma": 0.6},
    "architecture": {"sigma2": 0.01, "epsilon": 0.06, "gamma": 0.1},
}


def apply_preset(cfg: Config, name: str) -> Config:
    """Set the likelihood parameters of preset ``name`` on ``cfg`` (in place) and return it."""
    if name not in PRESETS:
        raise ConfigError(
            "--preset", f"unknown preset '{name}' (choose {', '.join(sorted(PRESETS))})"
        )
    for key, value in PRESETS[name].items():
        setattr(cfg.likelihood, key, value)
    return cfg
