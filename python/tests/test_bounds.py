"""The anchor-free CRLB through the bindings: the CLI's bound, the result's arrays, array layouts."""
import json
import subprocess

import numpy as np
import pytest

import skein
from conftest import CLI, SCENARIOS


@pytest.fixture
def paper():
    return skein.load_scenario(SCENARIOS / "paper-localization.yaml")


def relative_nodes(s):
    world = s.with_user(s.start)
    return skein.relative_frame(world).to_relative(world), world


@pytest.mark.parametrize("name", ["paper-localization.yaml", "paper-formation-nlos.yaml", "indoor-3d.yaml"])
def test_the_bound_is_the_clis(name):
    s = skein.load_scenario(SCENARIOS / name)
    nodes, world = relative_nodes(s)
    links, los = skein.links_within(world, s.obstacles, s.sensing["max_range_m"] or np.inf)
    r = skein.crlb(nodes, links, s.sensor_model, los=los)
    cli = json.loads(subprocess.run([str(CLI), "crlb", str(SCENARIOS / name), "--json", "-"],
                                    capture_output=True, text=True, check=True).stdout)
    assert r.rmse_m == cli["rmse_m"] and r.covariance.shape[1:] == (s.dimension, s.dimension)
    assert skein.scenario_crlb(s).rmse_m == cli["rmse_m"]
    for n, u in enumerate(cli["uavs"]):
        assert r.ids[n] == u["id"] and r.observable[n] == u["observable"]
        np.testing.assert_array_equal(r.covariance[n], np.array(u["covariance"]))
        assert r.semi_major_m[n] == u["ellipse"]["semi_major_m"]
        assert r.angle_deg[n] == u["ellipse"]["angle_deg"]


@pytest.mark.parametrize("name", ["paper-localization.yaml", "swarm-1000.yaml"])
def test_the_heading_bound_is_the_clis(name):
    s = skein.load_scenario(SCENARIOS / name)
    nodes, world = relative_nodes(s)
    links, los = skein.links_within(world, s.obstacles, s.sensing["max_range_m"] or np.inf)
    cli = json.loads(subprocess.run([str(CLI), "crlb", str(SCENARIOS / name), "--json", "-"],
                                    capture_output=True, text=True, check=True).stdout)
    assert np.degrees(skein.heading_bound(nodes, links, s.sensor_model, los=los)) == pytest.approx(cli["heading_deg"],
                                                                                                   rel=1e-12)


def test_the_result_arrays_are_consistent(paper):
    nodes, world = relative_nodes(paper)
    links, los = skein.all_links(world, paper.obstacles)
    r = skein.crlb(nodes, links, paper.sensor_model, los=los)
    n_u, d = paper.uav_count - 1, paper.dimension
    assert r.covariance.shape == (n_u, d, d) and r.semi_axes.shape == (n_u, d) and r.positions.shape == (d, n_u)
    np.testing.assert_array_equal(r.positions, nodes[:, 2:])
    assert r.rmse_m == pytest.approx(np.sqrt(np.trace(r.covariance, axis1=1, axis2=2).sum() / n_u), rel=1e-12)
    for n in range(n_u):
        eig = np.linalg.eigvalsh(r.covariance[n])
        assert r.semi_major_m[n] == pytest.approx(np.sqrt(eig[-1]), rel=1e-9)
        assert r.semi_minor_m[n] == pytest.approx(np.sqrt(eig[0]), rel=1e-9)
        major = r.axes[n][:, 0]
        np.testing.assert_allclose(r.covariance[n] @ major, eig[-1] * major, atol=1e-12)
    assert r.observable.all() and r.unobservable == [] and r.positive_definite


def test_an_unobservable_uav_is_reported_not_a_nan(paper):
    nodes, _ = relative_nodes(paper)
    links = np.array([[i, j] for i in range(paper.uav_count) for j in range(i + 1, paper.uav_count)])  # UAV 9 unlinked
    r = skein.crlb(nodes, links, paper.sensor_model)
    assert r.unobservable == [paper.uav_count] and not r.observable[-1]
    assert np.isfinite(r.rmse_m) and np.isfinite(r.covariance).all()


def test_c_and_fortran_ordered_inputs_give_the_same_bound(paper):
    nodes, world = relative_nodes(paper)
    links, los = skein.all_links(world)
    f = skein.crlb(np.asfortranarray(nodes), links, paper.sensor_model)
    c = skein.crlb(np.ascontiguousarray(nodes), np.ascontiguousarray(links), paper.sensor_model)
    assert f.rmse_m == c.rmse_m
    np.testing.assert_array_equal(f.covariance, c.covariance)


def test_bad_links_are_value_errors(paper):
    nodes, _ = relative_nodes(paper)
    with pytest.raises(ValueError, match=r"\(L, 2\)"):
        skein.crlb(nodes, np.array([[0, 1, 2]]), paper.sensor_model)
    with pytest.raises(ValueError, match="one flag per link"):
        skein.crlb(nodes, np.array([[0, 1]]), paper.sensor_model, los=np.array([True, False]))
