"""Model.uv and Fit.texture on the demo model, with known answers: the atlas splits the
model's triangles exactly, and a photo whose colour is a linear function of the pixel
position gives, at every seen vertex's UV, that function at the vertex's projection."""

import struct
import warnings
import zlib

import numpy as np
import pytest

import cafm
from conftest import DEMO_MODEL, project_pixels, rotation

H = W = 512


def write_png(path, pixels):
    """A minimal PNG writer (8-bit grey (H, W) or RGB (H, W, 3)), standard library only."""
    grey = pixels.ndim == 2
    h, w = pixels.shape[:2]
    raw = b"".join(b"\x00" + pixels[y].tobytes() for y in range(h))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0 if grey else 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def gradient_photo():
    """R = x/2, G = y/2, B = 100: linear in the pixel position, so bilinear sampling is
    exact and the colour at a surface point is known from its projection."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float64) + 0.5
    img = np.stack([x / 2, y / 2, np.full_like(x, 100.0)], axis=-1)
    return np.round(img).astype(np.uint8)


def expected(points):
    return np.column_stack([points[:, 0] / 2, points[:, 1] / 2, np.full(len(points), 100.0)])


@pytest.fixture(scope="module")
def fitted(demo):
    rot = rotation(5.0, 20.0, 0.0)
    pts = project_pixels(demo.landmarks("cat9"), 200.0, rot, np.array([256.0, 250.0]), H)
    return demo.fit(pts, scheme="cat9", image_height=H)


def test_uv_splits_the_model_triangles(demo):
    uv = demo.uv
    assert uv.triangles.shape == demo.triangles.shape
    # Each atlas triangle copies the model triangle at the same position, corner for corner.
    np.testing.assert_array_equal(uv.source[uv.triangles], demo.triangles)
    assert uv.uv.shape == (len(uv.source), 2)
    assert uv.uv.min() >= 0.0 and uv.uv.max() <= 1.0
    assert len(uv.source) >= demo.n_vertices
    assert set(np.unique(uv.source)) == set(range(demo.n_vertices))
    np.testing.assert_array_equal(uv.corner_uv, uv.uv[uv.triangles])
    assert uv.chart.shape == uv.source.shape and uv.chart.max() < uv.chart_count
    # Deterministic: another Model object of the same file gets the same bits.
    again = cafm.Model.load(DEMO_MODEL).uv
    np.testing.assert_array_equal(again.uv, uv.uv)
    np.testing.assert_array_equal(again.source, uv.source)
    assert "charts" in repr(uv)


def test_texture_at_seen_vertices_is_the_photo_at_their_projection(demo, fitted):
    tex = fitted.texture(gradient_photo(), size=512)
    assert tex.shape == (512, 512, 4) and tex.dtype == np.uint8
    assert set(np.unique(tex[..., 3])) <= {0, 64, 128, 192, 255}
    uv = demo.uv
    # Atlas vertices: texel under each UV, the vertex's projection and normal.
    col = np.clip((uv.uv[:, 0] * 512).astype(int), 0, 511)
    row = np.clip((uv.uv[:, 1] * 512).astype(int), 0, 511)
    texel = tex[row, col].astype(np.float64)
    proj = fitted.projected()[uv.source]
    posed = fitted.posed()
    tri = demo.triangles
    n = np.cross(posed[tri[:, 1]] - posed[tri[:, 0]], posed[tri[:, 2]] - posed[tri[:, 0]])
    normals = np.zeros_like(posed)
    for k in range(3):
        np.add.at(normals, tri[:, k], n)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    facing = normals[uv.source, 2]
    seen = texel[:, 3] == 255
    diff = np.abs(texel[seen, :3] - expected(proj[seen]))
    assert np.median(diff) <= 1.0, np.median(diff)
    assert np.percentile(diff, 90) <= 3.0
    assert seen[facing > 0.7].mean() > 0.8
    assert not seen[facing < -0.2].any()


def test_a_path_gives_the_array_s_texture_and_greyscale_warns(demo, fitted, tmp_path):
    photo = gradient_photo()
    path = tmp_path / "photo.png"
    write_png(path, photo)
    from_path = fitted.texture(path, size=256)
    np.testing.assert_array_equal(from_path, fitted.texture(photo, size=256))
    # RGBA arrays: alpha dropped.
    rgba = np.concatenate([photo, np.full((H, W, 1), 7, np.uint8)], axis=-1)
    np.testing.assert_array_equal(fitted.texture(rgba, size=256), from_path)
    grey = tmp_path / "grey.png"
    write_png(grey, photo[..., 1].copy())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = fitted.texture(str(grey), size=256)
    assert any("greyscale" in str(w.message) for w in caught), caught
    seen = t[..., 3] == 255
    # Grey copied to every channel.
    assert seen.any() and (t[seen, 0] == t[seen, 2]).all()


def test_bad_photos_are_errors(fitted, tmp_path):
    with pytest.raises(ValueError, match="uint8"):
        fitted.texture(gradient_photo().astype(np.float64))
    with pytest.raises(ValueError, match="shape"):
        fitted.texture(np.zeros((H, W), np.uint8))
    with pytest.raises(ValueError, match="image_height"):
        fitted.texture(np.zeros((H + 10, W, 3), np.uint8))
    with pytest.raises(FileNotFoundError):
        fitted.texture(tmp_path / "missing.jpg")
    (tmp_path / "junk.jpg").write_bytes(b"not a picture")
    with pytest.raises(ValueError, match="junk.jpg"):
        fitted.texture(tmp_path / "junk.jpg")
    with pytest.raises(ValueError):
        fitted.texture(gradient_photo(), size=8)
