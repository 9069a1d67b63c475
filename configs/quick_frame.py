"""``quick`` with the encode-once principal-frame encoder (issue 33; ``model.encoder_type = "frame"``,
``encode_once.FrameEncoder``): each episode puts its cloud in its principal frame, in each of the four
sign flips, runs ``quick``'s PointNet (3→64→128→256) on the four once, and turns the 32 vectors it
reads back into the cloud's frame; every step turns those vectors by the accumulated rotation
(``encode_once.turn_features``) instead of running the PointNet on the turned cloud, as ``quick_vn``
does with Vector Neurons.  The warm start sees each drawn cloud in ``oracle.pretrain_views`` states
from one encoding.  The heads as ``quick_vn``'s (FC 512→256, LSTM 256).  A fixed number of
updates, no time limit."""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "quick_frame"
    c["model"].update(encoder_type="frame", encoder=[64, 128, 256], frame_vectors=32, fc=[512, 256], lstm=256)
    c["train"]["num_updates"] = 3000
    c["oracle"].update(pretrain_updates=3000, pretrain_batch=256, pretrain_views=8)
    c["eval"].update(every=200)
    c["checkpoint"]["every"] = 200
    return c
