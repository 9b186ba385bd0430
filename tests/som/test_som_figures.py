import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

import train
from torch_ctrl import experiments
from torch_ctrl.experiments.som_figures import make_figures
from torch_ctrl.errors import ConfigError
from torch_ctrl.som import settings as som_settings
from torch_ctrl.som.sources import four_clusters, synthetic_swing_up

CONF = str(Path(__file__).resolve().parents[2] / "conf")


def config(*overrides: str):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=["experiment=som_figures", *overrides])


@pytest.mark.parametrize("som", ["batch", "online"])
def test_presets_compose_and_validate(som):
    cfg = config(f"som={som}")
    assert cfg.som.rule == som
    experiments.validate(cfg)


@pytest.mark.parametrize("override,message", [
    ("som.kernel=cone", "som.kernel='cone' is invalid"),
    ("som.alpha.start=2", "som.alpha.start=2.0 is invalid"),
    ("som.alpha.schedule=exponential", "som.alpha: schedule 'exponential' needs end > 0"),
    ("som.epochs=0", "som.epochs=0 is invalid"),
    ("som_figures.state.rows=0", "som_figures.state.rows=0 is invalid"),
    ("som_figures.source=robot", "som_figures.source='robot' is invalid"),
    ("som_figures.pendulum_trials=0", "som_figures.pendulum_trials=0 is invalid"),
    ("som_figures.basis=svd", "som_figures.basis='svd' is invalid"),
    ("som_figures.background=cubic", "som_figures.background='cubic' is invalid"),
    ("som_figures.spline_smoothing=0", "som_figures.spline_smoothing=0 is invalid"),
])
def test_bad_values_fail_naming_the_key(override, message):
    cfg = config(override)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        experiments.validate(cfg)


def test_a_good_width_end_reaches_the_settings():
    cfg = config("som.width.end=0.05", "som.width.schedule=exponential")
    experiments.validate(cfg)
    settings = som_settings.validate(cfg, "som")
    assert (settings.width.kind, settings.width.end) == ("exponential", 0.05)


@pytest.mark.slow
def test_run_writes_all_figures_and_summary(tmp_path, capsys):
    cfg = config("som_figures.samples=300", "som_figures.cluster_samples=80",
                 "som_figures.resolution=10", "som.epochs=5", "population=2",
                 "logger.tensorboard=false")
    train.train(cfg, tmp_path)
    result = capsys.readouterr().out.strip().splitlines()[-1]
    assert result.startswith("som_figures (pendulum): figure 4.1 quantization error")
    names = {p.name for p in (tmp_path / "figures").glob("*.png")}
    assert names == {"som_clusters.png", "som_state_value.png", "som_state_value_projected.png",
                     "som_state.png", "som_state_action.png"}
    saved = json.loads((tmp_path / "summary.json").read_text())
    figures = saved["figures"]
    # the objective reproduced from the parts: figure 4.1's maps trained again on the same data
    clusters, _ = four_clusters(80, seed=cfg.seed)
    som = som_settings.fit(clusters, 2, 2, som_settings.validate(cfg, "som"), cfg.seed, 2)
    assert saved["objective"] == pytest.approx(som.quantization_error(clusters).mean().item())
    assert saved["objective_direction"] == "minimize"
    assert len(figures["clusters"]["quantization_error"]) == 2
    assert figures["state"]["variance_kept"] == pytest.approx(1.0)  # data in R^2
    # four nodes on four well separated clusters: each node near a cluster (spread 0.5 in R^10)
    assert max(figures["clusters"]["quantization_error"]) < 2.0


def test_pca_of_the_data_and_the_spline_background_reach_the_figures():
    """Section 4.4's two proposals, ``som_figures.basis=data`` and ``.background=spline``: the
    background of figures 4.3-4.5 follows the samples' values far more closely than ``V`` at the
    lifted plane point, and figure 4.3's plane is the data's (two nodes span only a line)."""
    small = ["som_figures.source=synthetic", "som_figures.resolution=10", "som.epochs=5"]
    clusters, _ = four_clusters(40)
    visited = synthetic_swing_up(300)
    thesis = make_figures(clusters, visited, config(*small), None)
    both = make_figures(clusters, visited, config(*small, "som_figures.basis=data",
                                                  "som_figures.background=spline"), None)
    assert thesis["clusters"]["background_shift"] is None
    for name in ("state_value", "state_action"):
        assert both[name]["background_shift"] < 0.2 * thesis[name]["background_shift"]
    assert thesis["state_value"]["variance_kept"] == 1.0 > both["state_value"]["variance_kept"]
