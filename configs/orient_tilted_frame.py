"""The hemisphere agent of ``assets/models/orient_tilted`` (``configs/orient_tilted_local.py``: the
paper's action space, the mixture of procedural, Sweet Home 3D and 0 A.D. complete and partial
clouds, the warm start alone for 14,000 updates) with ``quick_frame``'s encode-once encoder
(issue 33): ``model.encoder_type = "frame"``, its heads (FC 512→256, LSTM 256) and its warm start
(256 states on 32 clouds, 8 states from each encoding).  No local surface features: they slowed
the frame encoder's learning (validation 0.61 against 0.77 within 15° after 1,000 updates of
``quick_frame``, 2026-12-20).  Trained on the same data as the shipped agent, so the two can be
compared on real shapes.  FlightGear stays out of training; the best checkpoint is chosen on the
Sweet Home 3D validation split, never on a test split.

Measured on 2026-12-21 (``results/quick_frame.md``; hemisphere, within 15°): 0.525 on the Sweet Home
3D test split and 0.556 on FlightGear's, against the shipped agent's 0.725 and 0.833.  Not shipped."""

from orient_tilted_local import get_config as tilted_local_config


def get_config():
    c = tilted_local_config()
    c["name"] = "orient_tilted_frame"
    c["model"].update(encoder_type="frame", encoder=[64, 128, 256], frame_vectors=32, fc=[512, 256], lstm=256,
                      local_scales=[])
    c["oracle"].update(pretrain_batch=256, pretrain_views=8)
    return c
