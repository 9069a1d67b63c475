"""Grasp-and-place in MuJoCo (issue 10): the paper's robot experiment (its Table 5).

An object lies on its side on a table.  One camera above and in front of the table scans it; an
up estimator (the trained model, the ground truth or a PCA-axis baseline) reads the up direction
from the scan alone; an analytic antipodal sampler proposes grasps on the scanned points; the
upright-guided selection (projection filter and angle selection) picks one; a parallel-jaw gripper
driven through a mocap weld (no arm, no IK) grasps, lifts, turns the object so that the predicted
up becomes +Z, sets it down and lets go.  A case succeeds when the object's up axis is within 15°
of +Z after 200 more control steps.

Modules
-------
``scene``       the MJCF scene built from a trimesh mesh: table, object (convex hull or CoACD
                pieces, mass and inertia from trimesh), the gripper of ``assets/gripper.xml``
``perception``  the partial scan (ray cast from the fixed camera), normals from the scan, and the
                pluggable up estimators (``ModelUp``, ``TruthUp``, ``PCAUp``)
``grasps``      the gripper's geometry, the antipodal sampler, the projection filter, the angle
                selection
``place``       the placement poses (upright and level)
``run``         one episode (approach, close, lift, transport and turn, lower, release, judge), the
                object sets, the cases and the threaded runner
``render``      the offscreen keyframe strip (EGL or OSMesa)
``arm``         the real arm (issue 34): the Franka Panda of ``gymnasium-robotics`` carrying the gripper,
                its scene and its inverse kinematics
``arm_episode`` the arm's episodes: the whole motion planned through the IK (the reachability check
                in the selection's filter), its replay, settling, the at-rest verdict and the
                cases (``experiments/grasp_arm.py``)
``depth``       the scene's own depth camera (MuJoCo rays: the arm and the table occlude) and the
                full-cloud variant
"""

from .grasps import Grasp, GripperSpec, projection_valid, sample_antipodal, select_grasp  # noqa: F401
from .perception import ModelUp, PCAUp, TruthUp, estimate_normals, scan_object  # noqa: F401
from .place import level_rotation, placement_rotation  # noqa: F401
from .scene import GraspError, ObjectModel, Scene, build_scene, prepare_object  # noqa: F401
