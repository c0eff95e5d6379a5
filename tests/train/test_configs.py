"""Every model x ablation composes; valid combinations take a training step, others say why."""

import pytest
import torch

from configs import compose_train
from roar_lab.build import ConfigError, datamodule_from_config, model_from_config, task_from_config

MODELS = ["roar", "io_roar", "paad", "cnn_lstm", "nmfnet", "graph_fusion"]
ABLATIONS = ["none", "no_state", "no_occlusion", "fixed_occlusion"]


@pytest.mark.parametrize("ablation", ABLATIONS)
@pytest.mark.parametrize("model", MODELS)
def test_every_combination_composes_and_steps(model, ablation, tiny_episodes):
    cfg = compose_train(f"model={model}", f"ablation={ablation}", f"data.root={tiny_episodes}",
                        "data.feature_cache=false", "data.batch_size=1", "data.window_length=2",
                        "data.window_stride=4", "data.colour_jitter_p=0.0")
    if ablation != "none" and model not in ("roar", "io_roar"):
        with pytest.raises(ConfigError, match="ROAR and IO-ROAR only"):
            model_from_config(cfg)
        return
    torch.manual_seed(0)
    network = model_from_config(cfg)
    task = task_from_config(cfg, network)
    data = datamodule_from_config(cfg, network)
    data.setup("fit")
    batch = next(iter(data.train_dataloader()))
    optimizer = task.configure_optimizers()
    loss = task.training_step(batch, 0)
    loss.backward()
    optimizer.step()
    assert torch.isfinite(loss)
    assert batch["camera"].shape[:2] == (1, 2)


def test_defaults_are_the_papers():
    cfg = compose_train()
    assert cfg.model.name == "roar" and cfg.ablation.name == "none" and cfg.horizon == 10
    assert cfg.loss.alpha == 6.21 and cfg.loss.beta == cfg.loss.gamma == pytest.approx(0.621)
    assert cfg.optimizer.lr == 0.0005 and cfg.optimizer.weight_decay == 0.00015
    assert cfg.data.window_length == 8 and cfg.data.preprocess.lidar_clip_m == 1.85
    for trainer in ("default", "cpu", "gpu", "smoke"):
        assert compose_train(f"trainer={trainer}").trainer.max_epochs >= 1
