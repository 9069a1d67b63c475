"""The default paths print no absl or orbax notices (issue 30): reading a model through the read-only
manager, as ``eval`` and the orient tool do, logs no warning."""

from __future__ import annotations

import logging
import os

from upright_jax.checkpoint import _reader, quiet_orbax

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_reading_a_shipped_model_logs_no_warning(caplog):
    caplog.set_level(logging.INFO)
    with _reader(os.path.join(REPO, "assets", "models", "orient")) as mngr:
        assert mngr.all_steps()  # it did open the model
    noisy = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert not noisy, [r.getMessage() for r in noisy]


def test_quiet_orbax_holds_back_warnings_only_and_restores_the_level(caplog):
    log = logging.getLogger("absl")
    before = log.level
    caplog.set_level(logging.INFO)
    with quiet_orbax():
        log.warning("a notice")
        log.error("a real error")
    assert log.level == before
    msgs = [r.getMessage() for r in caplog.records]
    assert "a notice" not in msgs and "a real error" in msgs
