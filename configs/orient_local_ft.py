"""The same mixture-weight fine-tune as ``configs/orient_0ad_ft.py``, for the shipped ensemble's
first member (issue 8): ``orient_local`` from ``runs/orient_local/best`` with Sweet Home 3D's
weight raised from 1.5 to 4.0 (complete and partial), lr 3e-4 on its own cosine schedule, 5,000
updates; everything else as ``orient_local`` (no 0 A.D. in its mixture).
"""

from orient_0ad_ft import furniture_finetune
from orient_local import get_config as local_config


def get_config():
    return furniture_finetune(local_config(), "orient_local_ft", "runs/orient_local/best")
