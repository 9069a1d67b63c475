"""``quick`` trained on the Sweet Home 3D training split (build data/sh3d.npz first, see README),
with a shorter budget: 2,400 warm-start updates and 600 rollout updates (about 14 minutes)."""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "quick_sh3d"
    c["data"]["source"] = "sh3d"
    c["oracle"]["pretrain_updates"] = 2400
    c["train"].update(num_updates=3000, time_limit_minutes=15.0)
    return c
