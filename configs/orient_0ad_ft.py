"""A mixture-weight ablation of the shipped ensemble's second member (issue 8): ``orient_0ad``
fine-tuned with Sweet Home 3D's weight raised from 1.5 to 4.0 (complete and partial), its share of
the drawn clouds from 3/7 to 8/12, everything else the same (augmentation, validation on the
Sweet Home 3D validation split).

Why: the classifier underfits furniture.  It scores 0.755 within 15° on Sweet Home 3D's own
training meshes under sphere rotations, below the collection's geometric ceiling of about 0.85
(``results/ambiguity.md``), while it is at 0.95 on the procedural library's.  The run starts from
``runs/orient_0ad/best`` (``train.init_from``) with a fresh optimiser, a lower learning rate and
its own cosine schedule, for 5,000 updates (about 14 minutes on 2 CPU cores).
"""

from orient_0ad import get_config as zeroad_config


def furniture_finetune(c: dict, name: str, init_from: str) -> dict:
    """``c`` fine-tuned from ``init_from`` with Sweet Home 3D's weight (complete and partial) at 4.0:
    a fresh optimiser, lr 3e-4 on its own cosine schedule, 5,000 updates."""
    c["name"] = name
    for e in c["data"]["mixture"]:
        if e["source"] in ("sh3d", "sh3d_partial"):
            e["weight"] = 4.0
    c["train"].update(init_from=init_from, num_updates=5000, lr=3e-4)
    return c


def get_config():
    return furniture_finetune(zeroad_config(), "orient_0ad_ft", "runs/orient_0ad/best")
