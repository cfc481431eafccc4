"""sq_fitting_node in-process: its parameters reach the fitter, out-of-range values are refused."""

from __future__ import annotations

import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rclpy.parameter import Parameter


@pytest.fixture
def fitting_node(ros_context):
    from rgbsq_fitting.sq_fitting_node import SqFittingNode

    node = SqFittingNode(
        context=ros_context, parameter_overrides=[Parameter("subscribe_clouds", value=False)]
    )
    yield node
    node.destroy_node()


def test_refine_workers_reaches_the_fitter_and_out_of_range_values_are_refused(fitting_node):
    assert fitting_node._fitter("full").config.refine_workers == 2  # the declared default
    for bad in (0, 17):
        (result,) = fitting_node.set_parameters([Parameter("refine_workers", value=bad)])
        assert not result.successful and "refine_workers" in result.reason
    assert fitting_node.get_parameter("refine_workers").value == 2
    (result,) = fitting_node.set_parameters([Parameter("refine_workers", value=1)])
    assert result.successful
    assert fitting_node._fitter("full").config.refine_workers == 1  # rebuilt with it


def test_a_refused_value_keeps_the_loaded_fitter(fitting_node):
    loaded = fitting_node._fitter("full")
    (result,) = fitting_node.set_parameters([Parameter("min_points", value=0)])
    assert not result.successful
    assert fitting_node._fitter("full") is loaded


def test_second_look_reaches_the_fitter_and_out_of_range_values_are_refused(fitting_node):
    assert fitting_node._fitter("full").config.second_look_deg == 0.0  # the declared default
    for bad in (-1.0, 360.0):
        (result,) = fitting_node.set_parameters([Parameter("second_look_deg", value=bad)])
        assert not result.successful
    (result,) = fitting_node.set_parameters([Parameter("second_look_deg", value=90.0)])
    assert result.successful
    assert fitting_node._fitter("full").config.second_look_deg == 90.0  # rebuilt with it
