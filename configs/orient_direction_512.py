"""The direction classifier fine-tuned with 512 points per cloud (issue 8).

``configs/orient_direction.py`` trained 20,000 updates at 256 points and was still improving at its
end; the 512-point ablation (``results/ablation_direction.md``) led the 256-point run by 0.03-0.07
within 15° from update 2,500 on, at twice the cost of an update.  Training 512 points from scratch
for as long would take four hours on 2 CPU cores, so this run starts from the shipped classifier's
parameters (``train.init_from``; a PointNet's pooling makes it independent of the number of points)
with a fresh optimiser, a lower learning rate and its own cosine schedule.  Everything else (data
mixture, augmentation, validation on the Sweet Home 3D validation split) is the same.

Run on 2026-12-16 (15,000 updates, 91 min, 2 CPU cores), starting from ``assets/models/orient`` as it
was then: the 256-point classifier of ``configs/orient_direction.py`` (update 19,500).  It did not
beat that model on validation (README, issue 8), so it is not shipped.  Since 2026-12-17 the shipped
classifier has local surface features (``configs/orient_local.py``) and other first-layer shapes, so
this config starts from the plain classifier's own run, ``runs/orient_direction/best``
(``-o train.init_from=DIR`` names another).
"""

from orient_direction import get_config as direction_config


def get_config():
    c = direction_config()
    c["name"] = "orient_direction_512"
    c["env"]["n_points"] = 512
    c["train"].update(init_from="runs/orient_direction/best", num_updates=15000, lr=3e-4, time_limit_minutes=95.0)
    return c
