"""The direction agent (``configs/quick_direction_agent.py``: the classifier's distribution,
encoded once per episode, as the agent's encoding) on the data of ``assets/models/orient_tilted``
(``configs/orient_tilted_local.py``: the mixture of procedural, Sweet Home 3D and 0 A.D. complete and
partial clouds, with its augmentation; hemisphere rotations, episodes from the input frame), so
the two can be compared on real shapes (issue 33).  FlightGear stays out of training; the best
checkpoint is chosen on the Sweet Home 3D validation split (complete and partial), never on a
test split.  A fixed 4,000 updates: 2,000 of warm start, then 2,000 rollout updates."""

from orient_tilted_local import get_config as tilted_local_config
from quick_direction_agent import get_config as direction_agent_config


def get_config():
    c = tilted_local_config()
    d = direction_agent_config()
    c["name"] = "orient_tilted_direction"
    c["model"] = d["model"]
    c["direction"] = d["direction"]
    c["train"].update(num_envs=d["train"]["num_envs"], num_updates=4000, aux_up_coef=0.0,
                      direction_coef=d["train"]["direction_coef"])
    c["oracle"].update(d["oracle"], pretrain_updates=2000)
    c["eval"].update(every=500)
    c["checkpoint"]["every"] = 500
    return c
