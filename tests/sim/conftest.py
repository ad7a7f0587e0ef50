"""Fixtures of the simulator tests: skip cleanly without the sim extra or an OpenGL context."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("dm_control")
pytest.importorskip("icub_models")


@pytest.fixture(scope="session")
def gl_context() -> None:
    """Skips the test when no OpenGL context can be made (MUJOCO_GL=egl on a headless box)."""
    import mujoco

    try:
        ctx = mujoco.GLContext(16, 16)
        ctx.make_current()
        ctx.free()
    except Exception as exc:  # the error type depends on the GL backend
        pytest.skip(f"no OpenGL context: {exc}")
