"""manip-design view as a process: it serves the page on loopback and stops on Ctrl-C."""

import signal
import subprocess
import sys
import urllib.request

import pytest
from ros_processes import CLI, node_environment
from view_browser import free_port

START_DEADLINE_S = 60.0
STOP_DEADLINE_S = 10.0
HTTP_TIMEOUT_S = 10.0


def read_line(process, prefix, deadline_s):
    """Return the first line of the process's stdout starting with `prefix`."""
    import selectors
    import time
    deadline = time.monotonic() + deadline_s
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if selector.select(timeout=max(deadline - time.monotonic(), 0.0)):
                line = process.stdout.readline()
                if not line:
                    break
                if line.startswith(prefix):
                    return line
    raise AssertionError(f'no line {prefix!r} within {deadline_s} s')


@pytest.mark.slow
def test_view_serves_the_page_on_loopback_and_stops_on_ctrl_c():
    port = free_port()
    process = subprocess.Popen(CLI + ['view', '--port', str(port)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               env=node_environment('OFF'))
    try:
        line = read_line(process, 'manip-design view: http://', START_DEADLINE_S)
        assert f'http://127.0.0.1:{port} (demo)' in line
        with urllib.request.urlopen(f'http://127.0.0.1:{port}/',
                                    timeout=HTTP_TIMEOUT_S) as response:
            assert response.status == 200
            assert b'<html' in response.read(4096).lower()
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=STOP_DEADLINE_S) == 0
        assert 'manip-design view: stopped' in process.stderr.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.parametrize('arguments', [['--port', '0'], ['--port', '70000']])
def test_a_bad_port_is_one_line_and_exit_2(arguments, capsys):
    from manip_design.cli import main
    assert main(['view'] + arguments) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and '--port must be 1 to 65535' in error


def test_an_address_not_of_this_machine_is_one_line_and_exit_2(capsys):
    from manip_design.cli import main
    # A documentation address (TEST-NET-3): binding it fails at once, nothing is sent.
    assert main(['view', '--host', '203.0.113.7']) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and 'cannot listen there' in error


def test_the_demo_view_needs_no_ros():
    # A fresh interpreter: the view's modules and the command's handler import no rclpy.
    code = ('import sys; import manip_design.view.server, manip_design.cli.view_commands; '
            'assert not [m for m in sys.modules if m.startswith("rclpy")], "rclpy imported"')
    subprocess.run([sys.executable, '-c', code], check=True, timeout=60,
                   env=node_environment('OFF'))
