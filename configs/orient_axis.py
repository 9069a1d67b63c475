"""`orient` with a coarse first guess: an axis head on the first pass picks which of the six signed
principal axes is up (a classification, trained on the warm start's unturned states), the episode
starts from the frame that puts that axis at ẑ, and the agent refines it (``eval.coarse = "axis"``:
validation, evaluation and the orient tool all start episodes this way)."""

from orient import get_config as orient_config


def get_config():
    c = orient_config()
    c["name"] = "orient_axis"
    c["model"]["axis_head"] = True
    c["train"]["axis_coef"] = 1.0
    c["eval"]["coarse"] = "axis"
    c["train"].update(num_updates=12000)
    c["oracle"]["pretrain_updates"] = 10500
    return c
