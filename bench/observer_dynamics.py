"""The observer against the arm's dynamics (issue 16 item 4): a lateral tip-load step while the arm rings.

`flop_ros.model.control.observer_runs.run_load_step`: the suite's arm (sheared, 3 points, Kelvin-Voigt,
the driver's stepper at 1 ms) held at 75 kPa common mode, a +x tip-load step at 0.5 s, the arm ringing
at its first bending mode afterwards; the observer fed at 250 Hz as the node is (the tip held over the
period, split into 1 ms ticks; or the full state, one tick per period). Before: `estimator: split` (the
former observer, unchanged: its inertial part filtered at 50 ms, the rest at 2 ms). After: the default
`estimator: momentum` from the tip, and from the state (`tip_source: state`).

Rows, with the issue's targets:
- 0.15 N step, noise-free: estimate overshoot <= 20 %, within 10 % of the step <= 0.1 s after it.
- 0.2 N step, tip noise 0.1 mm (1 sigma per axis, white, the driver's noise_std): lateral RMS error
  over the last 0.5 s of 1.5 s <= 10 % (of 0.2 N).
- 0.2 N step, plant E -10 % and +10 % (the model nominal): lateral RMS error <= 10 %.
The tick cost is in the `control` section.
"""

from __future__ import annotations

from flop_ros.model.control import ObserverParams
from flop_ros.model.control.observer_runs import LoadStepRun, run_load_step

#: (label, observer parameters, from the state)
ESTIMATORS: list[tuple[str, ObserverParams, bool]] = [
    ('before: split (tip)', ObserverParams(estimator='split'), False),
    ('after: momentum (tip)', ObserverParams(), False),
    ('after: momentum (state)', ObserverParams(), True),
]


def _settle(run: LoadStepRun) -> str:
    return 'never' if run.settle_s is None else f'{run.settle_s:.3f}'


def run() -> None:
    print('observer vs a lateral tip-load step on the held arm (75 kPa, sheared 3 points, Kelvin-Voigt), 250 Hz')
    print(f'{"estimator":26s} {"0.15 N: overshoot % / within 10 % [s]":>38s} {"noise 0.1 mm":>13s} '
          f'{"E -10 %":>8s} {"E +10 %":>8s}')
    for label, params, from_state in ESTIMATORS:
        step = run_load_step(params, 0.15, from_state=from_state)
        noisy = run_load_step(params, 0.2, noise_std=1e-4, from_state=from_state)
        soft = run_load_step(params, 0.2, youngs_scale=0.9, from_state=from_state)
        stiff = run_load_step(params, 0.2, youngs_scale=1.1, from_state=from_state)
        print(f'{label:26s} {step.overshoot_pct:24.1f} / {_settle(step):>11s} {noisy.rms_pct:12.1f}% '
              f'{soft.rms_pct:7.1f}% {stiff.rms_pct:7.1f}%', flush=True)
    print('targets: overshoot <= 20 %, within 10 % <= 0.1 s; RMS errors <= 10 % (noise 0.1 mm, E +-10 %); '
          f'the arm rang {step.tip_swing * 1e3:.2f} mm peak to peak after the step')
