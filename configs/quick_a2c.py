"""``quick`` with A2C alone (no oracle guidance, no auxiliary head; the same network, data and
rotations): the side-by-side comparison, given 12 minutes of wall time (compare with the guided
run's validation curve at the same time)."""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "quick_a2c"
    c["oracle"].update(imitation_coef=0.0, imitation_final=0.0, pretrain_updates=0)
    c["train"].update(aux_up_coef=0.0, num_updates=2000, time_limit_minutes=12.0)
    return c
