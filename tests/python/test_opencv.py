"""Interchange with cv::PCA's FileStorage layout: exact round trip through mlr's
own export, a file laid out as OpenCV writes it, and damaged files."""

import numpy as np
import pytest

import mlr
from conftest import structured


@pytest.fixture
def model(rng):
    X = structured(rng, 30, 200)
    return mlr.learn(X, n_components=4, preprocess=mlr.Preprocess.image(10, 20, 1, gray=False)), X


def test_round_trip_is_exact(tmp_path, model):
    e, _ = model
    path = tmp_path / "pca.xml"
    e.to_opencv(path)
    f = mlr.Eigenspace.from_opencv(path)
    np.testing.assert_array_equal(f.components, e.components)
    np.testing.assert_array_equal(f.mean, e.mean)
    np.testing.assert_array_equal(f.singular_values, e.singular_values)
    assert f.total_variance == e.total_variance and f.n_samples == e.n_samples
    assert f.preprocess == e.preprocess


def test_layout_is_what_cv_pca_reads(tmp_path, model):
    e, _ = model
    path = tmp_path / "pca.xml"
    e.to_opencv(path)
    text = path.read_text()
    assert "<name>PCA</name>" in text
    assert '<vectors type_id="opencv-matrix">\n  <rows>4</rows>\n  <cols>200</cols>' in text
    assert '<mean type_id="opencv-matrix">\n  <rows>200</rows>\n  <cols>1</cols>' in text
    # values are the covariance eigenvalues Lambda^2 / t
    block = text.split("<values")[1].split("<data>")[1].split("</data>")[0]
    values = np.array(block.split(), dtype=np.float64)
    np.testing.assert_allclose(values, e.eigenvalues / e.n_samples, rtol=1e-6)


def opencv_style_xml(vectors, values, mean):
    """What cv::PCA::write produces (no mlr_* keys)."""

    def matrix(name, m):
        m = np.atleast_2d(m)
        data = " ".join(f"{v:.8e}" for v in m.ravel())
        return (f'<{name} type_id="opencv-matrix">\n  <rows>{m.shape[0]}</rows>\n  <cols>{m.shape[1]}</cols>\n'
                f"  <dt>f</dt>\n  <data>\n    {data}</data></{name}>\n")

    return ('<?xml version="1.0"?>\n<opencv_storage>\n<name>PCA</name>\n' + matrix("vectors", vectors)
            + matrix("values", values.reshape(-1, 1)) + matrix("mean", mean.reshape(-1, 1)) + "</opencv_storage>\n")


def test_reads_a_plain_cv_pca_file(tmp_path, model):
    e, X = model
    path = tmp_path / "seed.xml"
    path.write_text(opencv_style_xml(e.components, e.eigenvalues / e.n_samples, e.mean))
    with pytest.raises(ValueError, match="n_samples"):
        mlr.Eigenspace.from_opencv(path)
    f = mlr.Eigenspace.from_opencv(path, n_samples=e.n_samples)
    np.testing.assert_allclose(f.components, e.components, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(f.singular_values, e.singular_values, rtol=1e-6)
    np.testing.assert_allclose(f.project(X[:3]), e.project(X[:3]), rtol=1e-4, atol=1e-3)
    assert f.preprocess == mlr.Preprocess.vector(200)


def test_comments_and_row_mean(tmp_path, model):
    e, _ = model
    text = opencv_style_xml(e.components, e.eigenvalues / e.n_samples, e.mean)
    text = text.replace("<name>PCA</name>", "<!-- written by hand -->\n<name>PCA</name>")
    text = text.replace("<rows>200</rows>\n  <cols>1</cols>", "<rows>1</rows>\n  <cols>200</cols>")
    path = tmp_path / "row.xml"
    path.write_text(text)
    f = mlr.Eigenspace.from_opencv(path, n_samples=30)
    np.testing.assert_allclose(f.mean, e.mean, rtol=1e-6)


def test_every_truncation_is_a_format_error(tmp_path, rng):
    e = mlr.learn(structured(rng, 6, 8), n_components=2)
    path = tmp_path / "pca.xml"
    e.to_opencv(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.xml"
    for length in range(len(data) - 1):
        cut.write_bytes(data[:length])
        with pytest.raises(mlr.FormatError, match="cut.xml"):
            mlr.Eigenspace.from_opencv(cut)


def test_byte_flips_never_crash(tmp_path, rng):
    e = mlr.learn(structured(rng, 6, 8), n_components=2)
    path = tmp_path / "pca.xml"
    e.to_opencv(path)
    data = bytearray(path.read_bytes())
    bad = tmp_path / "bad.xml"
    for _ in range(1500):
        flipped = bytearray(data)
        flipped[int(rng.integers(len(data)))] = int(rng.integers(0, 256))
        bad.write_bytes(bytes(flipped))
        try:
            mlr.Eigenspace.from_opencv(bad)
        except (mlr.FormatError, ValueError):
            pass  # a flip inside a number may also leave a valid file


@pytest.mark.parametrize(
    "text, message",
    [
        ("%YAML:1.0\nname: PCA\n", "YAML or JSON"),
        ('<?xml version="1.0"?>\n<opencv_storage>\n<name>LDA</name>\n</opencv_storage>\n', "not a cv::PCA"),
        ('<?xml version="1.0"?>\n<other/>\n', "root element"),
        ('<?xml version="1.0"?>\n<opencv_storage>\n<name>PCA</name>\n<vectors type_id="opencv-matrix">'
         "<rows>999999</rows><cols>999999</cols><dt>f</dt><data>1 2 3</data></vectors>"
         "<values type_id=\"opencv-matrix\"><rows>1</rows><cols>1</cols><dt>f</dt><data>1</data></values>"
         "<mean type_id=\"opencv-matrix\"><rows>1</rows><cols>1</cols><dt>f</dt><data>1</data></mean>"
         "</opencv_storage>\n", "only"),
        ("<?xml version=\"1.0\"?>\n" + "<a>" * 100, "deeper"),
    ],
)
def test_damaged_or_foreign(tmp_path, text, message):
    path = tmp_path / "x.xml"
    path.write_text(text)
    with pytest.raises(mlr.FormatError, match=message):
        mlr.Eigenspace.from_opencv(path, n_samples=10)
