"""A tiny configuration for the test suite and smoke runs: seconds on a CPU."""

from base import get_config as base_config


def get_config():
    c = base_config()
    c["name"] = "tiny"
    c["data"].update(n_shapes=32, stored_points=128)
    c["env"].update(n_points=64, t_max=6)
    c["model"].update(encoder=[16, 32], fc=[32], lstm=16)
    c["train"].update(num_envs=4, num_updates=6)
    c["oracle"].update(imitation_coef=0.5, imitation_final=0.5)
    c["eval"].update(every=3, n_val=8, batch=8)
    c["log"]["every"] = 1
    c["checkpoint"]["every"] = 2
    return c
