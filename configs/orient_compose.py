"""Scenes of upright shapes as augmentation (issue 31): the shipped ensemble's second classifier
(``assets/models/orient#1``, the ``orient_0ad_ft`` recipe) fine-tuned on its own mixture
(procedural, Sweet Home 3D and 0 A.D. train splits, complete and partial) with half of the drawn
clouds composed with another upright shape of the batch (``augment.compose``,
``a2c.compose_clouds``): set beside it on the same floor, or on its top.

Why: on kinds it never saw the classifier is close to a coin toss, and more collections in
training did not carry to them (``configs/orient_many.py``).  It learns which shape it is looking
at and how such shapes stand; a scene of two shapes on one floor is upright as a whole although no
collection has it, so the up must be read from what rests on what.

``configs/orient_0ad_ft2.py`` with ``augment.compose = 0.5``: a fresh optimiser, lr 3e-4 on its own
cosine schedule, a fixed 3,000 updates from ``assets/models/orient#1``; its control
(``-o augment.compose=0``) is ``orient_0ad_ft2``.  Not kept: on the leave-one-collection-out
yardstick the composed scenes scored 0.553 / 0.473 (mean over seven collections, complete /
partial, within 15°, the last save) against the control's 0.566 / 0.484
(``results/yardstick_ship.md``).
"""

from orient_0ad_ft2 import get_config as ft2_config


def get_config():
    c = ft2_config()
    c["name"] = "orient_compose"
    c["augment"]["compose"] = 0.5
    return c
