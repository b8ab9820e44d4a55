"""Field models: values, gradients against finite differences, Hessian bounds, grids, sensors."""

import numpy as np
import pytest

from fleet.core.fields import (
    FieldError,
    GaussianField,
    GaussianSumField,
    QuadraticField,
)
from fleet.core.sensor import Sensor
from fleet.errors import FleetError
from fleet.mission.field_spec import field_from_spec, read_grid

FIELDS = [
    GaussianField.isotropic(2.0, (3.0, -1.0), 7.0),
    GaussianField(1.0, (0.0, 0.0), ((40.0, 10.0), (10.0, 20.0))),
    QuadraticField(4.0, (1.0, 2.0), ((0.3, 0.1), (0.1, 0.2))),
    GaussianSumField((GaussianField.isotropic(1.0, (0, 0), 5.0),
                      GaussianField.isotropic(0.5, (20, 5), 8.0))),
]


def numeric_gradient(f, p, h=1e-5):
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    return np.stack([(f.value(p + ex) - f.value(p - ex)) / (2 * h),
                     (f.value(p + ey) - f.value(p - ey)) / (2 * h)], axis=-1)


def numeric_hessian_norm(f, p, h=1e-3):
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    gx = (f.gradient(p + ex) - f.gradient(p - ex)) / (2 * h)
    gy = (f.gradient(p + ey) - f.gradient(p - ey)) / (2 * h)
    hess = np.stack([gx, gy], axis=-1)
    return np.linalg.norm(hess, ord=2, axis=(-2, -1))


@pytest.mark.parametrize("field", FIELDS)
def test_gradient_matches_finite_differences_and_hessian_is_bounded(field):
    rng = np.random.default_rng(0)
    p = rng.uniform(-30, 30, (4, 50, 2))
    assert field.value(p).shape == (4, 50)
    np.testing.assert_allclose(field.gradient(p), numeric_gradient(field, p), atol=1e-6)
    assert numeric_hessian_norm(field, p).max() <= field.hessian_bound * (1 + 1e-4)


@pytest.mark.parametrize("field", FIELDS)
def test_source_is_the_maximum(field):
    src = field.source
    assert np.linalg.norm(field.gradient(src)) < 1e-6
    around = src + np.random.default_rng(1).normal(size=(100, 2))
    assert np.all(field.value(around) <= field.value(src))


def test_gaussian_hessian_bound_is_attained_at_the_centre():
    f = GaussianField.isotropic(3.0, (0, 0), 2.0)
    assert f.hessian_bound == pytest.approx(3.0 / 4.0)
    assert numeric_hessian_norm(f, np.zeros(2)) == pytest.approx(0.75, rel=1e-4)


def test_grid_reproduces_a_bilinear_function_and_its_gradient(tmp_path):
    xs, ys = np.linspace(-10, 10, 21), np.linspace(0, 30, 31)
    gx, gy = np.meshgrid(xs, ys)
    values = 2.0 + 0.5 * gx - 0.25 * gy + 0.01 * gx * gy
    np.save(tmp_path / "g.npy", values)
    f = read_grid(tmp_path / "g.npy", (-10, 10, 0, 30))
    p = np.array([[1.3, 4.7], [-9.9, 29.0], [10.0, 30.0]])
    x, y = p[:, 0], p[:, 1]
    np.testing.assert_allclose(f.value(p), 2.0 + 0.5 * x - 0.25 * y + 0.01 * x * y)
    np.testing.assert_allclose(f.gradient(p[:1]), [[0.5 + 0.01 * 4.7, -0.25 + 0.01 * 1.3]])


def test_grid_csv_and_outside_extent(tmp_path):
    path = tmp_path / "g.csv"
    path.write_text("0,1,2\n1,2,3\n2,3,9\n")
    f = read_grid(path, (0, 2, 0, 2))
    assert f.value(np.array([2.0, 2.0])) == pytest.approx(9.0)
    np.testing.assert_allclose(f.source, [2.0, 2.0])
    with pytest.raises(FieldError, match="outside the grid extent"):
        f.value(np.array([[1.0, 1.0], [5.0, 1.0]]))
    filled = read_grid(path, (0, 2, 0, 2), fill=-1.0)
    np.testing.assert_allclose(filled.value(np.array([[5.0, 1.0], [1.0, 1.0]])), [-1.0, 2.0])


def test_unreadable_grid_file_is_a_named_error(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\nx,y\n")
    with pytest.raises(FleetError, match="bad.csv"):
        field_from_spec({"kind": "grid", "path": "bad.csv", "extent": [0, 1, 0, 1]}, tmp_path)
    with pytest.raises(FleetError, match="missing.npy"):
        field_from_spec({"kind": "grid", "path": "missing.npy", "extent": [0, 1, 0, 1]}, tmp_path)


def test_spec_errors_name_the_key():
    with pytest.raises(FieldError, match="unknown key 'sdt'"):
        field_from_spec({"kind": "gaussian", "sdt": 3})
    with pytest.raises(FieldError, match="kind"):
        field_from_spec({"kind": "smoke"})
    with pytest.raises(FieldError, match="positive definite"):
        field_from_spec({"kind": "quadratic", "matrix": [[1, 0], [0, -1]]})
    f = field_from_spec({"kind": "gaussian_sum", "components": [{"std": 3}, {"centre": [9, 9]}]})
    assert isinstance(f, GaussianSumField)


def test_sensor_noise_is_seeded_and_unbiased():
    f = GaussianField.isotropic(1.0, (0, 0), 10.0)
    p = np.zeros((20000, 2))
    a = Sensor(f, noise_std=0.1, seed=4).read(p)
    b = Sensor(f, noise_std=0.1, seed=4).read(p)
    np.testing.assert_array_equal(a, b)
    assert abs(a.mean() - 1.0) < 0.005 and abs(a.std() - 0.1) < 0.005
    np.testing.assert_array_equal(Sensor(f).read(p[:3]), np.ones(3))
