"""Nonlinear control and observation with the unified form of Eq. 23 (Sec. IV of the paper).

Eq. 23 appends the inputs to the Ritz EOM (Eq. 19) as unknowns and closes the system with task rows,

    [ M(q)   -C_p  -C_f  -C_tau ] [ q_ddot ]   [ h(q, q_dot) ]
    [      A1           A2      ] [  p     ] = [      B      ]
                                  [  f     ]
                                  [  tau   ]

where M q_ddot = h + C_p p + C_f f + C_tau tau is the Ritz EOM (`RitzSystem.evaluate`: Q = h + C u is
linear in the loads vector, so every input matrix is an exact difference of two evaluations), p the
chamber pressures [Pa], f and tau the tip force [N] and torque [N m] in `flop_base`. The paper
integrates the augmented system twice and differentiates the inputs back out; here the algebraic
system is solved directly at every tick, which is the same thing without the two numerical
differentiations:

- forward simulation: A1 = 0, A2 = I, B = the inputs (`augmented_solve` reproduces M^-1 Q);
- tip-position control: A1 = tip-acceleration rows, B = desired tip acceleration + PID (`TipController`);
- configuration control: A1 = rows of any other node (`ControllerParams.node`) only where that is
  minimum phase (module tips); a mid point or a junction has right-half-plane zeros (one module's mid
  point +147 rad/s), so exact inversion is refused and `ConfigurationController` keeps A1 on the tip
  and maps the node setpoint onto it through the model's statics (B = the tip's reference + PID);
- tip-force control for a known position profile: position rows plus the force fixed to the
  desired force + PID on the force error (`ControllerParams.mode = 'force'`);
- shape-based tip-force estimation: p and tau known, f unknown, A1 = tip rows with B = the measured
  tip acceleration + PD stabilisation (`ForceObserver`; the axial row identifies the Young's modulus
  scale from the stretch under the known pressures), read by a generalized-momentum observer on the
  model's state or on the measured full state (docs/observer.md).

Pneumatic chambers only push, so control solves the task rows as a bounded least-squares problem
(`bounded_task_solve`): pressures stay in [p_min, p_max], the common-mode pressure of every module
is an extra (soft) row, a small Tikhonov term keeps the problem well posed, and the task residual
tells whether the demanded acceleration was reachable ("feasible") instead of raising. Three
pressures per module leave no freedom for full 3D tip control near the rest height (the common
mode sets the height), hence the default task is x, y of the tip plus the common-mode row.

The package, one file per idea: `augmented` (Eq. 23 and the input matrices), `bounded` (the bounded
task solve), `linearisation` (transmission zeros), `tip` (`TipController`), `configuration`
(`ConfigurationController`), `observer` (`ForceObserver`), `observer_runs` (the observer against a
tip-load step on the suite's arm), `filters`, `plants` (test plants and the closed-loop runners),
`prediction` (`CommandPath`: the lag, the delay and the disturbance estimate of the law), `_kernels`
(the compiled ticks), `warmup` (`compile_control_kernels`).

Units: SI throughout (m, s, N, N m, Pa); positions in `flop_base` (DESIGN.md section 2).
"""

from flop_ros.model.control.augmented import InputTerms, ModelTerms, augmented_solve
from flop_ros.model.control.bounded import BoundedSolution, bounded_lsq, bounded_task_solve
from flop_ros.model.control.configuration import ConfigurationController, ConfigurationParams
from flop_ros.model.control.filters import StateVariableFilter
from flop_ros.model.control.linearisation import TaskLinearisation, transmission_zeros
from flop_ros.model.control.observer import SCALE_RANGE, ForceObserver, ObserverOutput, ObserverParams
from flop_ros.model.control.plants import (
    CircleReference,
    ClosedLoopRun,
    LaggedPlant,
    TimedRun,
    lateral_spread,
    load_step_response,
    make_plant,
    off_nominal_robot,
    run_timed_loop,
    run_tip_tracking,
)
from flop_ros.model.control.prediction import CommandPath
from flop_ros.model.control.tip import ControllerParams, ControlOutput, TipController
from flop_ros.model.control.warmup import compile_control_kernels

__all__ = ['BoundedSolution', 'CircleReference', 'ClosedLoopRun', 'CommandPath', 'ConfigurationController',
           'ConfigurationParams', 'ControlOutput', 'ControllerParams', 'ForceObserver', 'InputTerms', 'LaggedPlant',
           'ModelTerms', 'ObserverOutput', 'ObserverParams', 'SCALE_RANGE', 'StateVariableFilter',
           'TaskLinearisation', 'TimedRun', 'TipController', 'augmented_solve', 'bounded_lsq', 'bounded_task_solve',
           'compile_control_kernels', 'lateral_spread', 'load_step_response', 'make_plant', 'off_nominal_robot',
           'run_timed_loop', 'run_tip_tracking', 'transmission_zeros']
