"""The shipped ensemble's second classifier, ``orient_0ad_ft`` (``assets/models/orient#1``),
fine-tuned on its own mixture (procedural, Sweet Home 3D and 0 A.D. train splits, complete and
partial) for a fixed 3,000 more updates, lr 3e-4 on its own cosine schedule, a fresh optimiser;
the last save is the model (no choice on a validation split).  Issue 31: a candidate for the
default, judged on the leave-one-collection-out yardstick.  Not shipped.

Alone it led the shipped ensemble on the yardstick (``results/yardstick_ship.md``: seven
collections, within 15°, TTA 1): a mean of 0.566 on complete clouds and 0.484 on partial scans,
its worst collection 0.259 / 0.290 (KiCad), against 0.519 / 0.454 and 0.233 / 0.283, and at the
tool's TTA 4 on the complete clouds 0.570 against 0.529 (``results/heldout_tta4_ft2.md``,
``results/heldout_tta4_ensemble.md``).  The lead comes from the kinds the ensemble's first member
never saw (0 A.D., Warzone 2100's buildings and structures).  On the kinds the tool's users miss
most it fell behind: through the command line on furniture files (Sweet Home 3D test and default
catalog, meshes and scans, ``results/orient_files_sphere_ft2.md`` against
``results/orient_files_sphere_default.md``) and on MegaGlest's units and statues.

Trained as the control of ``configs/orient_compose.py`` (``-o augment.compose=0``): the same
settings as this file but for the name.
"""

from orient_0ad_ft import get_config as ft_config


def get_config():
    c = ft_config()
    c["name"] = "orient_0ad_ft2"
    c["train"].update(init_from="assets/models/orient#1", num_updates=3000, lr=3e-4)
    return c
