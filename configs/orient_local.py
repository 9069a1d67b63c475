"""The direction classifier with local surface features (issue 8): ``configs/orient_direction.py``
with ``model.local_scales``, everything else the same (data mixture, schedule, augmentation, 75
minutes on 2 CPU cores, the best checkpoint chosen on the Sweet Home 3D validation split).

Each point enters the PointNet with, beside its coordinates, the shape of the surface around it:
its offset from the centroid of a Gaussian window and the window's covariance
(``networks.local_shape``; 9 numbers a scale).  The plain PointNet sees one point at a time, so a
flat base, a leg or a rim are only visible to it through the pooled envelope.  In the ablation
(``results/ablation_direction_local.md``, 4,000 updates of this schedule, same seed) the window of
0.08 led the plain classifier by 0.09-0.14 within 15° on the Sweet Home 3D validation split at
every validation, for 1.25× the cost of an update.
"""

from orient_direction import get_config as direction_config


def get_config():
    c = direction_config()
    c["name"] = "orient_local"
    c["model"]["local_scales"] = [0.08]
    return c
