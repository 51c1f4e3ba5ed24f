"""Shared fixtures. Outside data comes only from CAFM_MODEL_DIR, CAFM_CAT9_DIR and
CAFM_CAT9_PHOTOS_DIR: unset, a test that needs it is skipped with the reason, or fails when
CAFM_REQUIRE_DATA=1 (as CI runs it), like the Rust tests' cafm-testdata."""

import os
import pathlib

import numpy as np
import pytest

import cafm

REPO = pathlib.Path(__file__).resolve().parents[3]
DEMO_MODEL = REPO / "fixtures" / "demo" / "model.cafm"
DEMO_LANDMARKS = REPO / "fixtures" / "demo" / "landmarks.csv"


def data_dir(var):
    """The folder named by `var`; skip (or fail with CAFM_REQUIRE_DATA=1) when unset."""
    value = os.environ.get(var, "")
    if not value:
        if os.environ.get("CAFM_REQUIRE_DATA") == "1":
            pytest.fail(f"{var} is not set and CAFM_REQUIRE_DATA=1: this test needs it")
        pytest.skip(f"{var} not set")
    path = pathlib.Path(value)
    if not path.is_dir():
        pytest.fail(f"{var}={value} is not a folder")
    return path


@pytest.fixture(scope="session")
def model_dir():
    return data_dir("CAFM_MODEL_DIR")


@pytest.fixture(scope="session")
def release(model_dir):
    return cafm.Model.load(model_dir)


@pytest.fixture(scope="session")
def demo():
    return cafm.Model.load(DEMO_MODEL)


def rotation(pitch, yaw, roll):
    """R = Rz(roll)·Ry(yaw)·Rx(pitch), degrees (cafm-camera's convention)."""
    p, y, r = np.radians([pitch, yaw, roll])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ ry @ rx


def project_pixels(points3d, scale, rot, t, height):
    """eq. 3 in the y-up frame, then to pixels (y down): (x, H − y)."""
    up = scale * points3d @ rot[:2].T + t
    return np.column_stack([up[:, 0], height - up[:, 1]])
