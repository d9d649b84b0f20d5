import math
from pathlib import Path

import pytest

from psmscene.config import Config
from psmscene.errors import ConfigError


def test_paper_defaults() -> None:
    cfg = Config()
    assert cfg.likelihood.w_v == 0.7 and cfg.likelihood.w_c == 0.3
    assert cfg.likelihood.sigma2 == 0.04 and cfg.likelihood.gamma == 0.3
    assert cfg.likelihood.n_max == 10 and cfg.likelihood.epsilon == 0.1
    assert cfg.ground.normal_angle_max == pytest.approx(math.pi / 6)
    assert cfg.features.min_point_set_points == 100


def test_toml_round_trip(tmp_path: Path) -> None:
    cfg = Config()
    cfg.likelihood.gamma = 1.0
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    assert Config.load(path) == cfg


def test_bad_config_is_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[likelihood]\ngama = 1.0\n")
    with pytest.raises(ConfigError, match="unknown key 'gama'"):
        Config.load(path)
    path.write_text("[likelihood]\ngamma = 'x'\n")
    with pytest.raises(ConfigError, match="must be float"):
        Config.load(path)
    with pytest.raises(ConfigError, match="no such file"):
        Config.load(tmp_path / "none.toml")
