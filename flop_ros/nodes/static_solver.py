"""`flop_static_solver`: static equilibria on request (DESIGN.md section 4).

Set the parameters `pressures` [Pa], `tip_force` [N], `tip_torque` [N m] and `method`, then call
`~/solve` (std_srvs/Trigger). The response's `success` is the convergence and `message` is one JSON
object: converged, method, tip_position [m], tip_orientation (x, y, z, w), q, residual, iterations,
solve_time_ms, and `error` when it failed. A converged solve is also published, transient-local, on
`~/equilibrium/tip_pose` (PoseStamped) and `~/equilibrium/backbone` (Path), so a late subscriber
gets the last answer. The node solves its initial parameters once at start.

Methods: 'dynamics' (default) is the rest state of the suite's model form (the driver's RitzDynamics,
built from the shared model parameters), so a load on the driver settles where this says; 'ritz',
'ritz_galerkin', 'cosserat' and 'constant_curvature' are the static methods of `Manipulator.solve_static`
(the series ones at the suite's points_per_module). Each solve starts from the last converged answer
of the same method (warm start, ~0.1 ms) and falls back to a cold start if that fails.

Contact: with `contact_enabled` the tip rests on the driver's contact plane (the same `contact_*`
parameters; frictionless at rest, `flop_ros.model.contact.static_contact`) for every method; the JSON
answer then carries `contact_force` [N], the plane's force on the tip.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from numpy.typing import NDArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from flop_ros.model import STATIC_METHODS, ContactPlane, FlopError
from flop_ros.model.contact import static_contact
from flop_ros.model.kinematics import quaternion_from_matrix
from flop_ros.nodes.common import (
    BASE_FRAME,
    CONTACT_PARAMS,
    ModelConfig,
    Param,
    ParameterGuard,
    contact_plane,
    declare_model_parameters,
    declare_parameters,
    run_node,
)
from msg_bridges import diagnostic_array, diagnostic_status, path_from_points, pose_from_tip
from msg_bridges.diagnostics import OK, WARN

Array = NDArray[np.float64]
DYNAMICS = 'dynamics'
METHODS: tuple[str, ...] = (DYNAMICS, *STATIC_METHODS)
SERIES_METHODS = ('ritz', 'ritz_galerkin')
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


@dataclass(frozen=True)
class Solution:
    """One answer of the solver (what `~/solve` reports and the equilibrium topics show)."""

    method: str
    converged: bool
    q: Array
    tip_position: Array
    tip_orientation: Array
    residual: float
    iterations: int
    solve_time_ms: float
    error: str
    backbone: Array
    contact_force: Array | None = None

    def as_json(self) -> str:
        """The response text: one JSON object (non-finite numbers as null)."""
        def numbers(values: Array) -> list[float | None]:
            return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float).ravel()]
        out: dict[str, Any] = {
            'converged': self.converged, 'method': self.method, 'tip_position': numbers(self.tip_position),
            'tip_orientation': numbers(self.tip_orientation), 'q': numbers(self.q),
            'residual': self.residual if math.isfinite(self.residual) else None, 'iterations': self.iterations,
            'solve_time_ms': round(self.solve_time_ms, 4)}
        if self.contact_force is not None:
            out['contact_force'] = numbers(self.contact_force)
        if not self.converged:
            out['error'] = self.error
        return json.dumps(out)


class EquilibriumSolver:
    """The model side of the node: one solve per request, warm-started per method (no ROS).

    Args:
        config: the suite's model (its arm, form and points per module).
        backbone_points: points of the reported backbone.
    """

    def __init__(self, config: ModelConfig, backbone_points: int = 50) -> None:
        self.config = config
        self.robot = config.manipulator()
        self.dynamics = config.dynamics()
        self.backbone_points = backbone_points
        self._warm: dict[str, Array] = {}

    def solve(self, pressures: Sequence[float], tip_force: Sequence[float], tip_torque: Sequence[float],
              method: str, contact: ContactPlane | None = None) -> Solution:
        """The equilibrium for these inputs (on `contact` if given); a failure has converged False and the reason."""
        start = time.perf_counter()
        try:
            if contact is None:
                solution = self._warm_solve(pressures, tip_force, tip_torque, method)
            else:
                solution = self._contact_solve(pressures, tip_force, tip_torque, method, contact)
        except (FlopError, ValueError) as err:
            nan3 = np.full(3, np.nan)
            solution = Solution(method, False, np.empty(0), nan3, np.full(4, np.nan), math.inf, 0, 0.0, str(err),
                                np.empty((0, 3)))
        elapsed_ms = 1e3 * (time.perf_counter() - start)
        return Solution(**{**solution.__dict__, 'solve_time_ms': elapsed_ms})

    def _warm_solve(self, pressures: Sequence[float], tip_force: Sequence[float], tip_torque: Sequence[float],
                    method: str) -> Solution:
        """A solve from the last converged answer of the method, cold if that fails; a converged one is kept."""
        solution = self._solve(pressures, tip_force, tip_torque, method, self._warm.get(method))
        if not solution.converged and method in self._warm:  # the warm start led astray: start cold
            solution = self._solve(pressures, tip_force, tip_torque, method, None)
        if solution.converged:
            self._warm[method] = solution.q
        return solution

    def _contact_solve(self, pressures: Sequence[float], tip_force: Sequence[float], tip_torque: Sequence[float],
                       method: str, contact: ContactPlane) -> Solution:
        """The equilibrium with the tip on `contact`: the normal force by `static_contact` over warm solves."""
        last: list[Solution] = []

        def solve(force: Array) -> tuple[Array, bool]:
            last[:] = [self._warm_solve(pressures, force.tolist(), tip_torque, method)]
            return last[0].tip_position, last[0].converged

        f_n, _, converged = static_contact(solve, contact, tip_force)
        found = last[0]
        error = found.error if found.converged or not converged else 'an equilibrium on the way did not converge'
        return Solution(**{**found.__dict__, 'converged': converged, 'error': error,
                           'contact_force': f_n * np.asarray(contact.normal)})

    def _solve(self, pressures: Sequence[float], tip_force: Sequence[float], tip_torque: Sequence[float],
               method: str, q0: Array | None) -> Solution:
        if method == DYNAMICS:
            rest = self.dynamics.equilibrium(pressures, tip_force, tip_torque, q0=q0)
            system = self.dynamics.system
            finite = bool(np.all(np.isfinite(rest.q)))
            frame = system.tip_frame(rest.q) if finite else np.full((3, 3), np.nan)
            backbone = system.backbone(rest.q, self.backbone_points) if finite else np.empty((0, 3))
            orientation = quaternion_from_matrix(frame) if finite else np.full(4, np.nan)
            return Solution(DYNAMICS, rest.converged, rest.q, rest.tip_position, orientation, rest.residual,
                            rest.iterations, 0.0, rest.message, backbone)
        points = self.config.points_per_module
        eq = self.robot.solve_static(pressures, tip_force, tip_torque, method=method,  # type: ignore[arg-type]
                                     q0=q0 if method in SERIES_METHODS else None, points_per_module=points)
        finite = bool(np.all(np.isfinite(eq.points)))
        backbone = eq.backbone(self.backbone_points) if finite else np.empty((0, 3))
        orientation = eq.tip_orientation if finite else np.full(4, np.nan)
        return Solution(method, eq.converged, eq.q, eq.tip_position, orientation, eq.residual, eq.iterations, 0.0,
                        eq.message, backbone)


class StaticSolverNode(Node):
    """The `flop_static_solver` node (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('flop_static_solver', **kwargs)
        self.config = declare_model_parameters(self)
        n_inputs = self.config.n_inputs
        self.specs = [
            BASE_FRAME,
            Param('pressures', [0.0] * n_inputs, 'gauge pressures of the request, [m0_p1, m0_p2, m0_p3, m1_p1, ...]',
                  'Pa', 0.0, None, length=n_inputs),
            Param('tip_force', [0.0, 0.0, 0.0], 'tip force of the request in the base frame', 'N', length=3),
            Param('tip_torque', [0.0, 0.0, 0.0], 'tip torque of the request in the base frame', 'N m', length=3),
            Param('method', DYNAMICS, "solver: 'dynamics' = rest state of the suite's model form (what the driver "
                  'settles to), or a static method of the Python API', choices=METHODS),
            Param('backbone_points', 50, 'points of ~/equilibrium/backbone', '', 2, 1000, read_only=True),
            *CONTACT_PARAMS,
        ]
        self.values = declare_parameters(self, self.specs)
        self.guard = ParameterGuard(self, self.specs, check=_contact_problem, apply=self.values.update)
        self.solver = EquilibriumSolver(self.config, self.values['backbone_points'])
        self.tip_pub = self.create_publisher(PoseStamped, '~/equilibrium/tip_pose', LATCHED)
        self.backbone_pub = self.create_publisher(Path, '~/equilibrium/backbone', LATCHED)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self.counts = {'solves': 0, 'failed_solves': 0}
        self.last: Solution | None = None
        self.create_service(Trigger, '~/solve', self.solve_callback)
        self.create_timer(1.0, self.diagnostics_callback, clock=Clock(clock_type=ClockType.STEADY_TIME))  # wall clock
        first = self.answer()
        self.get_logger().info(f'ready: {self.resolve_service_name("~/solve")} answers for the parameters '
                               f'(method {first.method}: first solve {first.solve_time_ms:.1f} ms)')

    def answer(self) -> Solution:
        """Solve the current parameters, count it, publish a converged answer."""
        v = self.values
        solution = self.solver.solve(v['pressures'], v['tip_force'], v['tip_torque'], v['method'], contact_plane(v))
        self.counts['solves'] += 1
        self.last = solution
        if solution.converged:
            header = Header(stamp=self.get_clock().now().to_msg(), frame_id=v['base_frame'])
            self.tip_pub.publish(pose_from_tip(solution.tip_position, solution.tip_orientation, header))
            self.backbone_pub.publish(path_from_points(solution.backbone, header))
        else:
            self.counts['failed_solves'] += 1
            self.get_logger().warning(f'{solution.method} solve failed: {solution.error}')
        return solution

    def solve_callback(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """`~/solve`: success = converged, message = the JSON answer."""
        solution = self.answer()
        response.success = solution.converged
        response.message = solution.as_json()
        return response

    def diagnostics_callback(self) -> None:
        """Counters and the last solve on `diagnostics` (1 Hz)."""
        last = self.last
        level = OK if last is None or last.converged else WARN
        text = 'ok' if last is None or last.converged else f'last solve failed: {last.error}'
        values: dict[str, object] = {**self.counts, 'method': self.values['method']}
        if last is not None:
            values.update(last_converged=last.converged, last_solve_time_ms=last.solve_time_ms,
                          last_iterations=last.iterations)
        header = Header(stamp=self.get_clock().now().to_msg(), frame_id=self.values['base_frame'])
        status = diagnostic_status(f'{self.get_fully_qualified_name().lstrip("/")}: solve', level, text, values)
        self.diagnostics_pub.publish(diagnostic_array(header, [status]))


def _contact_problem(values: dict[str, Any]) -> str | None:
    """Why the `contact_*` values describe no plane, or None."""
    try:
        contact_plane(values)
    except FlopError as err:
        return str(err)
    return None


def main(args: Sequence[str] | None = None) -> int:
    """Console script `flop_static_solver`."""
    return run_node(StaticSolverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
