"""flop_bringup --view: the viewer joins any bringup in its namespace, with its model and clock."""

from pathlib import Path

from flop_ros.bringup import load_bringup, main, viewer_spec


def test_the_viewer_takes_the_suites_namespace_params_files_and_clock():
    suite = load_bringup('demo', namespace='/arm1')
    spec = viewer_spec(suite, 8090)
    assert spec.executable == 'flop_viewer' and spec.namespace == '/arm1'
    assert [p.name for p in spec.params_files] == ['stiff_flop.yaml']  # controller.yaml is the controller's only
    assert spec.parameters == {'port': 8090, 'use_sim_time': True}
    live = viewer_spec(load_bringup('live'), 8080)
    assert live.namespace == '' and live.parameters['use_sim_time'] is False


def test_view_adds_the_viewer_to_the_commands(capsys):
    assert main(['suite', '--view', '--check']) == 0
    out = capsys.readouterr().out
    assert 'viewer: open http://127.0.0.1:8080' in out
    line = next(text for text in out.splitlines() if text.startswith('[bringup] viewer: flop_viewer'))
    assert "'port': 8080" in line and Path(line.split('--params-file ')[1].split()[0]).name == 'stiff_flop.yaml'
