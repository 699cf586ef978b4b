"""Shared builds for the hardware tests: build123d is slow, so each size is built once."""

from __future__ import annotations

import pytest
from dummyarm.hardware.model import Model, build_model
from dummyarm.hardware.paper_set import RANGE_CORNERS_MM, paper_models
from dummyarm.params import HardwareParams, load

OFF_PAPER_SIZES = RANGE_CORNERS_MM  # the range's corners, not the paper's sizes


@pytest.fixture(scope="session")
def params() -> HardwareParams:
    return load()


@pytest.fixture(scope="session")
def paper(params) -> dict[tuple[float, float], Model]:
    return paper_models(params)


@pytest.fixture(scope="session")
def models(params, paper) -> dict[tuple[float, float], Model]:
    """The paper's six sizes and two corners of the range."""
    extra = {size: build_model(params.with_lengths(*size)) for size in OFF_PAPER_SIZES}
    return {**paper, **extra}


@pytest.fixture(scope="session")
def built_meshes(paper, params):
    """The (300, 200) model's parts as print-oriented meshes, the way the STL files hold them."""
    from dummyarm.hardware.export import print_orientation
    from dummyarm.hardware.mesh import to_mesh

    model = paper[(300.0, 200.0)]
    bed = tuple(float(v) for v in params.print["bed_mm"])
    return model, {n: to_mesh(print_orientation(pp, bed), n) for n, pp in model.parts.items()}
