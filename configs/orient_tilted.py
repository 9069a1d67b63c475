"""The model of ``orient --roughly-upright`` (assets/models/orient_tilted): shapes that are already
roughly upright (up within 90° of the given axis), tilted by up to the paper's hemisphere of
rotations.  The paper's action space (±4° about x or y, or stop; the greedy oracle reaches
0.95–0.98 within 15° on hemisphere rotations, results/oracle_ceiling.txt), episodes from the input
frame, trained on a mixture of complete and partial clouds of the procedural library and of the
Sweet Home 3D training split.  FlightGear is left out on purpose: all of it stays the held-out real
collection.  Augmentation as in ``configs/orient.py``.  Otherwise the ``quick`` recipe (oracle warm
start, then rollouts with A2C + DAgger), with the best checkpoint chosen on the Sweet Home 3D
validation split (complete and partial), never on a test split.  About 40 minutes on 2 CPU cores."""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "orient_tilted"
    c["data"]["mixture"] = [
        {"source": "procedural", "scan": "complete", "weight": 1.0},
        {"source": "procedural", "scan": "partial", "weight": 1.0},
        {"source": "sh3d", "weight": 1.5},
        {"source": "sh3d_partial", "weight": 1.5},
    ]
    c["augment"].update(noise_std=0.01, scale=0.15, density=1.5)
    c["train"].update(num_updates=7000)
    c["oracle"]["pretrain_updates"] = 6000
    c["eval"].update(every=500, n_val=400, val_sources=["sh3d", "sh3d_partial"])
    c["checkpoint"]["every"] = 500
    return c
