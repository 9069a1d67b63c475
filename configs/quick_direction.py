"""Time to accuracy (issue 12) with the direction classifier: the shipped model's recipe
(``configs/orient_local.py``: one PointNet pass with local surface features scores 218 up
directions of the cloud's principal frame, trained supervised by cross-entropy) on ``quick``'s
data, the procedural library's complete clouds, for 2,000 updates (about ten minutes on 2 CPU cores).

Evaluated under the paper's hemisphere protocol with its prior: the answer is kept to the upper
half (``eval.coarse = "axis_upper"``; up is within 90° of +z under hemisphere rotations), in
validation as in ``python -m upright_jax.eval``.  The network itself is full-sphere: it sees the
cloud in its principal frame, so the training rotations do not change what it learns.  For inputs
in any orientation, upside down included, score it with ``eval --rotations sphere --coarse none``
(the prior would be wrong for them; the orient tool reads ``eval.coarse`` from the config too).

Not an agent: no rollout, no action space.  It is the fastest route found here to the issue's
target; the agent recipes (``quick``, ``quick_local``) stay for the paper's method.
"""

from orient_local import get_config as local_config


def get_config():
    c = local_config()
    c["name"] = "quick_direction"
    c["data"].update(source="procedural", scan="complete", n_shapes=4000, stored_points=1024, mixture=[])
    c["env"].update(rotations="hemisphere")
    # a fixed count, no wall-clock limit: the same model on every machine (about 10 minutes on a slow
    # 2-core machine, 5 on a fast one; issue 30)
    c["train"].update(num_envs=64, num_updates=2000)
    c["eval"].update(every=250, n_val=256, val_sources=[], coarse="axis_upper")
    c["log"]["every"] = 25
    c["checkpoint"]["every"] = 250
    return c
