"""A file's own frame as evidence that its up is a coordinate axis (issue 31, files as they come):
modelled shapes in their stored frame pass, the same shapes turned at random almost never do."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from upright_jax.orient.geometry import axis_evidence


def shapes() -> dict:
    table = trimesh.util.concatenate([trimesh.creation.box((1.2, 0.8, 0.05))] + [
        trimesh.creation.box((0.05, 0.05, 0.7)).apply_translation([x, y, -0.35])
        for x in (-0.55, 0.55) for y in (-0.35, 0.35)])
    return {"box": trimesh.creation.box((1.0, 0.6, 0.3)), "table": table,
            "bottle": trimesh.creation.cylinder(0.2, 1.0, sections=32),
            "cone": trimesh.creation.cone(0.3, 1.0, sections=24)}


def test_stored_frames_pass_under_every_axis_rotation():
    # the 24 rotations between signed axes keep the evidence: the up is then another axis
    cube = Rotation.create_group("O").as_matrix()
    assert len(cube) == 24
    for name, m in shapes().items():
        for R in cube:
            ev = axis_evidence(m.vertices @ R.T, m.faces)
            assert ev["aligned"], (name, ev)


def test_random_rotations_rarely_pass():
    n = 400
    for name, m in shapes().items():
        fires = sum(axis_evidence(m.vertices @ Rotation.random(random_state=i).as_matrix().T, m.faces)["aligned"]
                    for i in range(n))
        assert fires / n <= 0.03, (name, fires)


def test_clouds_use_the_principal_axes_and_a_sphere_has_none():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(2000, 3)) * [3.0, 2.0, 1.0]
    ev = axis_evidence(pts)
    assert ev["area_on_axes"] is None and ev["aligned"] and ev["pca_off_deg"] < 2.0
    turned = pts @ Rotation.random(random_state=3).as_matrix().T
    assert not axis_evidence(turned)["aligned"]
    sphere = trimesh.creation.icosphere(3)
    ev = axis_evidence(sphere.vertices @ Rotation.random(random_state=1).as_matrix().T, sphere.faces)
    assert ev["pca_off_deg"] is None and not ev["aligned"]


def test_the_shipped_model_takes_an_axis_for_a_file_in_its_own_frame_and_the_free_answer_otherwise():
    import os

    from upright_jax.orient import Orienter

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    o = Orienter(checkpoint=os.path.join(repo, "assets", "models", "orient"), tta=1, batch_size=2)
    assert o.frame_evidence and o.axis_calibration is not None
    table = shapes()["table"]
    quarter = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # exported +Y up
    stored = table.vertices @ quarter.T
    turned = table.vertices @ Rotation.random(random_state=5).as_matrix().T
    preds = o.predict([o.sample(stored, table.faces), o.sample(turned, table.faces)])
    for v, p in zip((stored, turned), preds):
        kind, nrm = "solid", None
        extra = {k: np.asarray(x).tolist() for k, x in p.items() if k not in ("up", "confidence", "steps")}
        free = o._finish(p["up"], p["confidence"], p["steps"], kind, nrm, extra, axis_frame=False)
        chosen = o._finish(p["up"], p["confidence"], p["steps"], kind, nrm, extra, o.frame_is_evidence(v, table.faces))
        if v is stored:
            assert chosen.axis_frame
            # exactly one of the six signed axes, the one the axis-aligned mode picks from the same pass
            assert np.count_nonzero(np.abs(chosen.up) > 1 - 1e-9) == 1
            np.testing.assert_allclose(chosen.up, np.asarray(p["axis_up"]), atol=1e-6)
            assert all(np.count_nonzero(np.abs(a["up"]) > 1 - 1e-9) == 1 for a in chosen.alternatives)
            assert chosen.p_correct == o.axis_calibration(chosen.confidence)
        else:
            assert not chosen.axis_frame
            np.testing.assert_array_equal(chosen.up, free.up)
            assert chosen.p_correct == free.p_correct
