"""The hemisphere agent with local surface features and 0 A.D.'s shapes (issues 8 and 11):
``assets/models/orient_tilted`` (the model that ``orient --roughly-upright --checkpoint
assets/models/orient_tilted`` serves), retrained.

``configs/orient_tilted.py`` (the paper's action space, episodes from the input frame, the mixture of
procedural and Sweet Home 3D complete and partial clouds) with three changes, each of which helped
elsewhere and none of which that agent had:

- ``model.local_scales = [0.08]``: each point enters the PointNet with the shape of the surface
  around it (``networks.local_shape``).  It lifted the direction classifier by 0.09-0.14 within 15°
  on the Sweet Home 3D validation split (``results/ablation_direction_local.md``) and the partial-
  scan agent of Table 1 to 0.863 on procedural partial clouds (``results/table1_procedural_local.md``).
- 0 A.D.'s objects in the mixture (``data/zeroad.npz``, ``data/zeroad_partial.npz``), as in
  ``configs/orient_0ad.py``: about 1,000 more real training meshes.
- The warm start alone, for the whole run, on a cosine schedule: ``orient_tilted``'s best checkpoint
  came from its warm start (update 5,500 of a 6,000-update warm start), as ``quick``'s did
  (``results/time_to_accuracy.md``), so the rollout phase is dropped.

Its shipped run was stopped at 65 minutes of wall time on 2 CPU cores; the config now runs its full count.  FlightGear stays out of
training.  The best checkpoint is chosen on the Sweet Home 3D validation split (complete and
partial), never on a test split; whether it replaces anything is decided by the rule in
``results/tilted_local_rule.md``, written before it was trained.
"""

from orient_tilted import get_config as tilted_config


def get_config():
    c = tilted_config()
    c["name"] = "orient_tilted_local"
    c["model"]["local_scales"] = [0.08]
    c["data"]["mixture"] = c["data"]["mixture"] + [
        {"source": "zeroad", "weight": 1.0},
        {"source": "zeroad_partial", "weight": 1.0},
    ]
    c["train"].update(num_updates=14000)
    c["oracle"]["pretrain_updates"] = 14000
    c["eval"].update(every=1000)
    c["checkpoint"]["every"] = 1000
    return c
