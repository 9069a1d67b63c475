"""The direction classifier with local surface features, trained on more real shapes (issue 8):
``configs/orient_local.py`` with 0 A.D.'s objects (``data/zeroad.npz``, ``data/zeroad_partial.npz``:
about 1,000 training meshes of buildings, ships and carts, people, animals, trees, rocks and
props, Debian ``0ad-data``) added to the mixture, everything else the same (schedule, seed,
augmentation; the best checkpoint chosen on the Sweet Home 3D validation split).

The one-variable ablation behind it: ``orient_local`` plateaued at about 0.54 within 15° on the
Sweet Home 3D validation split after 10,000 of its 20,000 updates, with about 640 real training
meshes, all furniture.  FlightGear is still left out: all of it stays the collection the model
never saw.
"""

from orient_local import get_config as local_config


def get_config():
    c = local_config()
    c["name"] = "orient_0ad"
    c["data"]["mixture"] = c["data"]["mixture"] + [
        {"source": "zeroad", "weight": 1.0},
        {"source": "zeroad_partial", "weight": 1.0},
    ]
    return c
