"""The supervised BaseNet baseline at ``quick`` sizes: PointNet + FC regression of the up vector (L2)."""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "basenet"
    c["model"]["kind"] = "basenet"
    c["train"].update(num_updates=8000, num_envs=32)
    c["oracle"].update(imitation_coef=0.0, imitation_final=0.0)
    c["eval"]["every"] = 1000
    c["log"]["every"] = 50
    c["checkpoint"]["every"] = 1000
    return c
