"""The two things pusupu needs of rclpy that its public API (rclpy 7.1.6, ROS 2 Jazzy, the
version pinned in requirements.txt) does not offer; nothing else in pusupu reaches past
rclpy's public API. ``test/test_rclpy_adapter.py`` checks both against the
installed rclpy, so a new rclpy whose internals changed shape fails there, not in a run.

* :func:`parameter_overrides`: the values a node was given (``--params-file``, ``-p``,
  ``parameter_overrides=``) for the names it has not declared (yet). pusupu refuses a
  params-file key its node does not declare (a typo must not be ignored) and must know
  whether ``use_sim_time`` was given before it sets its default. rclpy keeps these only
  in ``Node._parameter_overrides``; its public alternatives do not fit:
  ``automatically_declare_parameters_from_overrides`` declares every key without its
  descriptor (the node's declarations then fail as already declared), and
  ``allow_undeclared_parameters`` accepts the typo silently.
* :func:`guard_change_state`: rclpy's ``change_state`` service callback
  (``LifecycleNode.__on_change_state``, name-mangled) raises an ``RCLError`` for a
  transition not valid in the current state, inside the executor, which ends the node.
  There is no hook for it; the one way is to wrap the callback of the node's
  ``ChangeState`` service (found through the public ``Node.services``), so that such a
  request is answered ``success=False``, as rclcpp answers it.
"""

from __future__ import annotations

from typing import Callable, Mapping

from lifecycle_msgs.srv import ChangeState
from rclpy.node import Node
from rclpy.parameter import Parameter

#: the rclpy version these accesses were written and tested for
RCLPY_VERSION = "7.1.6"


def parameter_overrides(node: Node) -> Mapping[str, Parameter]:
    """The parameter overrides the node was constructed with: name -> Parameter (from
    params files, ``-p`` arguments and ``parameter_overrides=``), declared or not."""
    return node._parameter_overrides


def change_state_service(node: Node):
    """The node's lifecycle ``change_state`` service (None when rclpy made none:
    ``enable_communication_interface=False``)."""
    return next((s for s in node.services if s.srv_type is ChangeState), None)


def guard_change_state(node: Node, on_refused: Callable[[ChangeState.Request, Exception], None]) -> bool:
    """Answer a ``change_state`` request that rclpy's callback raises for with
    ``success=False`` (after ``on_refused(request, exception)``) instead of letting it
    end the executor. False when the node has no such service."""
    srv = change_state_service(node)
    if srv is None:
        return False
    original = srv.callback

    def change_state(req, resp):
        try:
            return original(req, resp)
        except Exception as exc:  # noqa: BLE001 - RCLError: transition not registered
            on_refused(req, exc)
            resp.success = False
            return resp
    srv.callback = change_state
    return True
