"""The same mixture-weight fine-tune as ``configs/orient_0ad_ft.py``, for the shipped ensemble's
first member (issue 8): ``orient_local`` from ``runs/orient_local/best`` with Sweet Home 3D's
weight raised from 1.5 to 4.0 (complete and partial), lr 3e-4 on its own cosine schedule, 5,000
updates; everything else as ``orient_local`` (no 0 A.D. in its mixture).
"""

from orient_local import get_config as local_config


def get_config():
    c = local_config()
    c["name"] = "orient_local_ft"
    for e in c["data"]["mixture"]:
        if e["source"] in ("sh3d", "sh3d_partial"):
            e["weight"] = 4.0
    c["train"].update(init_from="runs/orient_local/best", num_updates=5000, lr=3e-4, time_limit_minutes=25.0)
    return c
