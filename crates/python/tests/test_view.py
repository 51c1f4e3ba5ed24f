"""cafm.view(out): the run viewer from Python serves the run's pages and JSON in the
background and refuses a folder without a run."""

import json
import urllib.request

import pytest

import cafm
from conftest import DEMO_LANDMARKS, DEMO_MODEL


def get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.status, r.headers, r.read()


def test_view_serves_a_fitted_run_in_the_background(tmp_path):
    out = tmp_path / "run"
    summary = cafm.fit_dataset(str(DEMO_MODEL), str(DEMO_LANDMARKS), str(out),
                               outputs="params,landmarks,meshes-glb")
    url = cafm.view(out)
    assert url.startswith("http://127.0.0.1:") and url.endswith("/")
    status, headers, body = get(url + "api/rows?limit=1000&sort=name")
    rows = json.loads(body)
    assert status == 200 and rows["total"] == summary["rows"]
    images = [r["image"] for r in rows["rows"]]
    assert images == sorted(images) and len(images) == summary["rows"]
    first = rows["rows"][0]
    status, headers, glb = get(url + first["mesh"].lstrip("/"))
    assert glb[:4] == b"glTF" and headers["Content-Type"] == "model/gltf-binary"
    status, _, page = get(url)
    assert b"cafm" in page
    # A second viewer of the same run gets its own port.
    assert cafm.view(out) != url


def test_view_refuses_a_folder_without_a_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="no fitted run"):
        cafm.view(tmp_path)
    with pytest.raises(FileNotFoundError, match="no such folder"):
        cafm.view(tmp_path / "missing")
    with pytest.raises(OSError):
        (tmp_path / "params.csv").write_text("image,status\na.jpg,ok\n")
        cafm.view(tmp_path, host="not-an-address")
