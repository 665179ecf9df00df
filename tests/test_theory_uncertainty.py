"""Standard errors of a calibrated theory propagated from the model file's covariance
(theory.uncertainty), against a Monte Carlo over the same covariance."""

import dataclasses
import math

import numpy as np
import pytest

from theory import solve
from theory.model import F0Paper, G0Paper
from theory.modelfile import ModelSpec
from theory.kit.scene import Scene
from theory.uncertainty import parameters, solution_se, with_parameter
from theory.walllaw import PowerLawWall, wall_build

SCENE = Scene.load("inputs/validate-bb-small.toml")
SE = [0.0008, 0.07]
CORR = [[1.0, -0.4], [-0.4, 1.0]]


def _spec(walls=None, walls_fit=None):
    fit = {"parameters": ["g0.nu_s", "f0.coeff"], "values": [0.585, 2.7], "se": SE, "correlation": CORR}
    return ModelSpec(0.7, 0.53, G0Paper(0.585), F0Paper(coeff=2.7), fit=fit, walls=walls, walls_fit=walls_fit or {})


def test_the_propagated_error_matches_a_monte_carlo_over_the_covariance():
    spec = _spec()
    se = solution_se(spec, SCENE)
    names, cov = parameters(spec)
    rng = np.random.default_rng(1)
    draws = rng.multivariate_normal([0.585, 2.7], cov, size=150)
    sp = [solve("BB", 1.0, **with_parameter(with_parameter(spec, "g0.nu_s", a), "f0.coeff", b).solve_kwargs(SCENE)
                ).stress_ratio for a, b in draws]
    assert se["stress_ratio"] == pytest.approx(np.std(sp, ddof=1), rel=0.2)
    assert se["parameters"] == names


def test_the_wall_laws_errors_count_only_where_the_law_holds():
    law = dataclasses.replace(PowerLawWall(2.9, 1.0, 1.0, 0.8), build=wall_build(SCENE))
    wf = {"free": ["slip_coeff", "dissipation_coeff"], "covariance": [[0.3 ** 2, 0.0], [0.0, 0.2 ** 2]]}
    with_law = solution_se(_spec(law, wf), SCENE)
    assert with_law["parameters"][-2:] == ["walls.slip_coeff", "walls.dissipation_coeff"]
    assert with_law["stress_ratio"] > solution_se(_spec(), SCENE)["stress_ratio"]
    other = dataclasses.replace(law, build=law.build | {"wall_layout": "regular"})
    assert solution_se(_spec(other, wf), SCENE)["parameters"] == ["g0.nu_s", "f0.coeff"]


def test_a_model_without_a_fit_has_no_error():
    assert solution_se(ModelSpec(0.7, 0.53, G0Paper(0.587), F0Paper()), SCENE) == {}
    assert math.isfinite(solve("BB", 1.0, H=10.0).stress_ratio)


def test_solve_with_a_model_file_prints_the_propagated_errors(tmp_path, shearband_json):
    from theory.modelfile import dumps, mapping

    fit = {"parameters": ["g0.nu_s", "f0.coeff"], "values": [0.585, 2.7], "se": SE, "correlation": CORR}
    path = tmp_path / "model.toml"
    path.write_text(dumps(mapping(0.7, 0.53, G0Paper(0.585), F0Paper(coeff=2.7), fit=fit)))
    d = shearband_json("solve", "inputs/validate-bb-small.toml", "--model", path, "--json")
    assert d["stress_ratio_se"] == pytest.approx(solution_se(_spec(), SCENE)["stress_ratio"], rel=1e-9)
    assert d["thickness_se"] > 0
    assert d["walls"].startswith("Eqs. 11-12")
