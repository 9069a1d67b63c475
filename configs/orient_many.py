"""The shipped ensemble's second classifier fine-tuned on many collections (issue 31).

The shipped classifiers trained on the procedural library, Sweet Home 3D and 0 A.D. only: every
real shape they saw is furniture or a strategy game's unit.  On kinds they never saw they are
close to a coin toss (``results/cross_collection.md``).  This run starts from the shipped
ensemble's second member (``assets/models/orient#1``) and fine-tunes it with a fresh optimiser,
lr 3e-4 on its own cosine schedule, for a fixed 5,000 updates, on a mixture that adds the train
splits of FlightGear (aircraft and vehicles), Warzone 2100 (vehicles, structures, props) and KiCad
(electronic parts), complete and partial scans each, with near-duplicates of the other collections
removed (``data/*_unique.npz``).  The best checkpoint is chosen on the validation splits of every
collection it trains on, pooled.

``HOLDOUT`` names the collections kept out of training entirely, so that what the run gains on them
measures kinds never seen: MegaGlest (human figures, animals, buildings) and the Sweet Home 3D
default catalog (furniture of other kinds than the furniture library's).

Measured (``results/many_collections_heldout.md``, sphere rotations, TTA 1): on the two collections
it never saw, the fine-tuned classifier is within the 95 % interval of the one it started from
(MegaGlest 0.629 against 0.620 complete, 0.527 against 0.541 partial; the default catalog 0.446
against 0.413, 0.408 against 0.418), so it was not shipped.
"""

from orient_0ad_ft import get_config as ft_config

HOLDOUT = ("megaglest", "sh3d_default")
NEW = ("flightgear", "warzone_unique", "kicad_unique", "megaglest_unique", "sh3d_default")


def many_collections(name: str, holdout=HOLDOUT) -> dict:
    """The run, with the collections of ``holdout`` (names or name prefixes) kept out of it."""
    c = ft_config()
    c["name"] = name
    for src in NEW:
        if src.split("_")[0] in holdout or src in holdout:
            continue
        partial = src.replace("_unique", "") + "_partial" + ("_unique" if src.endswith("_unique") else "")
        c["data"]["mixture"] += [{"source": src, "weight": 1.0}, {"source": partial, "weight": 1.0}]
    c["train"].update(init_from="assets/models/orient#1", num_updates=5000, lr=3e-4)
    c["eval"]["val_sources"] = [str(e["source"]) for e in c["data"]["mixture"] if e["source"] != "procedural"]
    c["eval"]["n_val"] = 600
    return c


def get_config():
    return many_collections("orient_many")
