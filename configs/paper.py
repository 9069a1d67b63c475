"""The paper's sizes: 2048 points, PointNet 3→64→128→1024, FC 512→256→128, LSTM 128,
ω = 4°, t_max = 20, γ = 0.4, β = 0.1, Adam lr 1e-3 (weight decay 1e-4, ×0.7 every 20 epochs), batch 4."""

from base import get_config as base_config


def get_config():
    c = base_config()
    c["name"] = "paper"
    c["data"]["n_shapes"] = 10000
    c["train"].update(num_envs=4, num_updates=1_500_000, weight_decay=1e-4, lr_schedule="step",
                      lr_decay_every=120_000, lr_decay_factor=0.7)
    return c
