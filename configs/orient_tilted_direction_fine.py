"""``configs/orient_tilted_direction.py`` (the direction agent on the data of
``assets/models/orient_tilted``: procedural, Sweet Home 3D and 0 A.D., complete and partial) with the
main job's changes (``configs/quick_direction_agent_fine.py``): 512 points, its PointNet pooled by
max alone, and moves of ±8° and ±2°.  Issue 33: the main job's recipe judged on real shapes against
the agent shipped today, on the same training data.  A fixed 4,000 updates (2,000 of warm start);
the best checkpoint is chosen on the Sweet Home 3D validation split, never on a test split."""

from orient_tilted_direction import get_config as tilted_direction_config
from quick_direction_agent_fine import get_config as fine_config


def get_config():
    c = tilted_direction_config()
    f = fine_config()
    c["name"] = "orient_tilted_direction_fine"
    c["env"].update(n_points=f["env"]["n_points"], step_degrees=f["env"]["step_degrees"])
    c["model"]["pool"] = f["model"]["pool"]
    return c
