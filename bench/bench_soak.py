"""Soak benchmark of the bring-up: client processes call its services, goals run meanwhile.

Starts `manip-design bringup` (the three nodes in one process) and 4 client processes, each
making N calls (default 5000: 20k in all) to the model node's services solve_igm,
solve_dgm, solve_idm and evaluate_design: a seeded mix of valid requests, each answer
checked against the core's own value, and about one in ten invalid ones (NaN, wrong array
lengths, unreachable points, invalid designs, unknown names), each answer checked for its
typed error code. A call whose response does not come is sent again, as
`manip-design call --retries` does. When a quarter of the calls are done, an optimisation
goal runs to its end (its design checked against the core's); at three fifths a second,
longer goal is cancelled once it runs.

After the load, the bursts a cell fires, each a few times: 50 concurrent solve_igm requests
from one client (with the package's deep queue, names.SERVICE_QOS, and with rclpy's default
queue of 10, as a plain client has it), and 20 goals sent at once, a cancel of the first
sent meanwhile: every request must be answered, every goal get its goal response (accepted,
or rejected at goal time as the optimiser runs another), the cancel its reply.

Prints per client and in total: calls, failures (no answer after the retries, or a wrong
answer), retries, latency median and p99; the goals; and the bring-up's resident memory
(VmRSS) after the clients' warm-up and at the end. Targets: no failed call, RSS growth
below 5 MB over 20k calls. Writes bench/results/soak.json.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in a ROS domain of the run's
own; the calls are counted and every wait has a deadline within a global one (--deadline),
so the benchmark ends by itself. The bring-up is stopped with SIGINT (then killed if it
does not end). Run: python bench/bench_soak.py [--calls N] [--clients C] [--deadline S]
[--burst-rounds R] [--burst-wait S]
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import platform
import select
import signal
import subprocess
import sys
import threading
import time

import numpy as np
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile

from manip_design.action import OptimiseDesign
from manip_design.cli.ros_commands import DEFAULT_RETRIES
from manip_design.criteria.criterion import angle_margin_point, evaluate_design
from manip_design.model import dynamics
from manip_design.model.kinematics import dgm, igm, jacobian, passive_joints
from manip_design.model.params import Design, DESIGN_NAMES, InertiaReading, load_params, MassModel
from manip_design.msg import Design as DesignMsg
from manip_design.optimise import load_optimise_config, make_grid, Method, optimise
from manip_design.ros.client import ClientTimeout, Kind, RosClient
from manip_design.ros.names import SERVICE_QOS
from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM

# The node-process helpers the multi-process tests use (they are not part of the package).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from ros_processes import (  # noqa: E402, I100
    CLI, DISCOVERY_VARIABLE, DOMAIN_VARIABLE, LOCALHOST, node_environment, private_domain_id,
    stop_processes)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / 'results' / 'soak.json'
DEFAULT_CLIENTS = 4
DEFAULT_CALLS = 5000
# The whole run, start-up and stop included; 20k calls take about a minute on 2 cores.
DEFAULT_DEADLINE_S = 600.0
START_DEADLINE_S = 60.0
STOP_DEADLINE_S = 10.0
# Per call, the retries included (shared out evenly among the attempts, as in
# manip-design call); the retries are the command line's default.
CALL_DEADLINE_S = 6.0
CALL_RETRIES = DEFAULT_RETRIES
# Calls of each client before the measurement (the first calls fill the caches and the
# middleware's buffers: they are not growth); not counted.
WARMUP_CALLS = 50
# Distinct requests of each service and kind per client, drawn from at random.
POOL_SIZE = 40
# A client reports its progress every so many calls.
PROGRESS_EVERY = 10
INVALID_SHARE = 0.1
SERVICE_MIX = {'solve_igm': 0.3, 'solve_dgm': 0.3, 'solve_idm': 0.3, 'evaluate_design': 0.1}
SERVICE_TYPES = {'solve_igm': SolveIGM, 'solve_dgm': SolveDGM, 'solve_idm': SolveIDM,
                 'evaluate_design': EvaluateDesign}
ACTION_NAME = 'optimise_design'
# The node and the core compute the same formulas (the node on plain floats): they agree to
# rounding; an answer to another request is off by far more.
RTOL, ATOL = 1e-9, 1e-12
SEED = 20151217
# When the goals start, as a share of all the calls done.
GOAL_AT, CANCEL_AT = 0.25, 0.6
# The goal run to its end: brute force over 15^4 designs around the report's grid centre,
# a few seconds; the cancelled one: 31^4 designs, which would take minutes.
GOAL_GRID = {'step': 0.02, 'n': 7}
CANCEL_GRID = {'step': 0.01, 'n': 15}
# The cancel is sent once the cancelled goal's first feedback came (it runs), or after this.
CANCEL_AFTER_S = 2.0
GOAL_DEADLINE_S = 300.0
RSS_SAMPLE_S = 0.5
TARGET_CALLS = 20000
TARGET_RSS_GROWTH_MB = 5.0
MB = 1e6
# Wrong answers quoted per client in the results.
MAX_QUOTED_ERRORS = 5
BURST_REQUESTS = 50
BURST_GOALS = 20
BURST_ROUNDS = 5
BURST_DEADLINE_S = 30.0
# rclpy's default queue of a client's responses (qos_profile_services_default).
DEFAULT_CLIENT_DEPTH = 10
# The first goal of a burst runs long (41^4 designs) until it is cancelled; the others are
# 3^4-design brute forces.
BURST_LONG_GOAL = {'method': 'brute', 'n_min': [20], 'n_max': [20], 'step': [0.001]}
BURST_SHORT_GOAL = {'method': 'brute', 'n_min': [1], 'n_max': [1]}


# --- the requests and the answers expected (in the clients) -------------------------------


@dataclass(frozen=True)
class Case:
    """One request and the answer it must get: its result code and, when 0, its values."""

    service: str
    request: object
    code: int
    values: dict = field(default_factory=dict)

    def wrong(self, response):
        """Return what is wrong with `response`, or None if it is the expected answer."""
        if response.code != self.code:
            return (f'{self.service}: code {response.code} ({response.message[:80]!r}), '
                    f'expected {self.code}')
        for name, expected in self.values.items():
            actual = np.asarray(getattr(response, name), dtype=float)
            if actual.shape != np.shape(expected) or not np.allclose(
                    actual, expected, rtol=RTOL, atol=ATOL):
                return f'{self.service}: {name} = {actual.tolist()}, the core: {expected}'
        return None


def design_msg(design):
    """Return the Design message of a Design (or of any five values by name)."""
    return DesignMsg(l1=float(design.L1), l2=float(design.L2), l3=float(design.L3),
                     l=float(design.l), alpha=float(design.alpha))


@dataclass(frozen=True)
class BadDesign:
    """Values of a design message that no Design takes (a negative or a zero length)."""

    L1: float = 0.6
    L2: float = 0.5
    L3: float = 0.2
    l: float = 0.15  # noqa: E741 (the report's name)
    alpha: float = 0.0


def configurations(rng, count):
    """Return `count` active-joint configurations of the working range, shape (count, 2)."""
    return rng.uniform([-1.0, 0.3], [2.5, 2.8], size=(count, 2))


def igm_cases(rng, params):
    """Return the valid SolveIGM cases: points the arm reaches, either branch."""
    design, gamma_min = params.design, params.criterion.gamma_min
    branches = [SolveIGM.Request.BRANCH_REPORT, SolveIGM.Request.BRANCH_OTHER]
    cases = []
    for q in configurations(rng, POOL_SIZE):
        x_ee = dgm(q, design)
        branch = branches[int(rng.integers(len(branches)))]
        q_active = igm(x_ee, design, branch).q_active
        margin = angle_margin_point(*q_active, design, gamma_min)
        cases.append(Case('solve_igm', SolveIGM.Request(x=x_ee[0], y=x_ee[1], branch=branch),
                          SolveIGM.Response.SUCCESS, {
                              'q': q_active, 'q_passive': passive_joints(q_active, design),
                              'reachable': True, 'within_limits': margin >= 0.0}))
    return cases


def dgm_cases(rng, params):
    """Return the valid SolveDGM cases."""
    design = params.design
    cases = []
    for q in configurations(rng, POOL_SIZE):
        x_ee = dgm(q, design)
        cases.append(Case('solve_dgm', SolveDGM.Request(q=q.tolist()), SolveDGM.Response.SUCCESS,
                          {'x': x_ee[0], 'y': x_ee[1], 'jacobian': jacobian(q, design).ravel(),
                           'q_passive': passive_joints(q, design)}))
    return cases


def idm_cases(rng, params):
    """Return the valid SolveIDM cases: either inertia reading, with and without a force."""
    mass = params.mass
    physical = MassModel.from_mu(mass.mu, gravity=mass.gravity,
                                 inertia=InertiaReading.PHYSICAL)
    readings = {'': mass, SolveIDM.Request.INERTIA_PHYSICAL: physical}
    cases = []
    for q in configurations(rng, POOL_SIZE):
        qd, qdd = rng.normal(size=2), rng.normal(size=2)
        force = rng.normal(scale=50.0, size=2) if rng.random() < 0.5 else None
        reading = list(readings)[int(rng.integers(len(readings)))]
        model = dynamics.build_model(params.design, readings[reading])
        data = dynamics.create_data(model)
        tau = dynamics.inverse_dynamics(model, data, q, qd, qdd, force)
        request = SolveIDM.Request(q=q.tolist(), qd=qd.tolist(), qdd=qdd.tolist(),
                                   force=[] if force is None else force.tolist(),
                                   inertia=reading)
        cases.append(Case('solve_idm', request, SolveIDM.Response.SUCCESS, {
            'tau': tau, 'mass_matrix': data.mass_matrix.ravel(), 'gravity': data.gravity_torques,
            'velocity_torques': data.velocity_torques, 'force_torques': data.force_torques}))
    return cases


def evaluate_cases(rng, params):
    """Return the valid EvaluateDesign cases: the node's design and designs near it."""
    nominal = params.design.xi
    spread = np.array([0.05, 0.05, 0.05, 0.02, 0.2])
    cases = []
    for index in range(POOL_SIZE):
        use_design = index % 4 != 0
        while True:
            design = (Design.from_xi(nominal + rng.uniform(-1.0, 1.0, 5) * spread)
                      if use_design else params.design)
            expected = evaluate_design(design, params.mass, params.criterion)
            # A design that fails a workspace point is answered UNREACHABLE or SINGULAR,
            # not SUCCESS: the valid cases are the designs with a finite torque bound.
            if math.isfinite(expected.tau_max):
                break
        request = EvaluateDesign.Request(use_design=use_design, design=design_msg(design))
        cases.append(Case('evaluate_design', request, EvaluateDesign.Response.SUCCESS, {
            'tau_max': expected.tau_max, 'min_j': expected.min_J,
            'feasible': expected.feasible}))
    return cases


def invalid_cases():
    """Return requests every service must refuse, each with its typed code."""
    nan, inf = math.nan, math.inf
    igm_r, dgm_r, idm_r, eval_r = (SolveIGM.Response, SolveDGM.Response, SolveIDM.Response,
                                   EvaluateDesign.Response)
    q = [0.5, 1.2]
    return {
        'solve_igm': [
            Case('solve_igm', SolveIGM.Request(x=nan, y=0.4), igm_r.INVALID_INPUT),
            Case('solve_igm', SolveIGM.Request(x=-0.5, y=inf), igm_r.INVALID_INPUT),
            Case('solve_igm', SolveIGM.Request(x=2.0, y=2.0), igm_r.UNREACHABLE),
            Case('solve_igm', SolveIGM.Request(x=-0.5, y=0.4, branch='sideways'),
                 igm_r.INVALID_INPUT),
            Case('solve_igm', SolveIGM.Request(x=-0.5, y=0.4, use_design=True,
                                               design=design_msg(BadDesign(L1=-0.6))),
                 igm_r.INVALID_DESIGN)],
        'solve_dgm': [
            Case('solve_dgm', SolveDGM.Request(q=[0.5]), dgm_r.INVALID_INPUT),
            Case('solve_dgm', SolveDGM.Request(q=[0.5, 1.2, 0.1]), dgm_r.INVALID_INPUT),
            Case('solve_dgm', SolveDGM.Request(q=[inf, 1.2]), dgm_r.INVALID_INPUT),
            Case('solve_dgm', SolveDGM.Request(q=q, use_design=True,
                                               design=design_msg(BadDesign(L2=0.0))),
                 dgm_r.INVALID_DESIGN)],
        'solve_idm': [
            Case('solve_idm', SolveIDM.Request(q=q, qd=[1.0, 2.0, 3.0]), idm_r.INVALID_INPUT),
            Case('solve_idm', SolveIDM.Request(q=[nan, 1.2]), idm_r.INVALID_INPUT),
            Case('solve_idm', SolveIDM.Request(q=q, inertia='heavy'), idm_r.INVALID_INPUT),
            Case('solve_idm', SolveIDM.Request(q=q, force=[1.0]), idm_r.INVALID_INPUT)],
        'evaluate_design': [
            Case('evaluate_design', EvaluateDesign.Request(inertia='heavy'),
                 eval_r.INVALID_INPUT),
            Case('evaluate_design', EvaluateDesign.Request(
                use_design=True, design=design_msg(BadDesign(L3=-0.2))), eval_r.INVALID_DESIGN)],
    }


def case_pools(rng, params):
    """Return {(service, valid): [Case, ...]} for every service."""
    builders = {'solve_igm': igm_cases, 'solve_dgm': dgm_cases, 'solve_idm': idm_cases,
                'evaluate_design': evaluate_cases}
    pools = {(service, True): build(rng, params) for service, build in builders.items()}
    pools.update({(service, False): cases for service, cases in invalid_cases().items()})
    return pools


def schedule(rng, pools, count):
    """Return `count` cases drawn from the pools: services by SERVICE_MIX, some invalid."""
    services = rng.choice(list(SERVICE_MIX), size=count, p=list(SERVICE_MIX.values()))
    valid = rng.random(count) >= INVALID_SHARE
    cases = []
    for service, is_valid in zip(services, valid):
        pool = pools[(str(service), bool(is_valid))]
        cases.append(pool[int(rng.integers(len(pool)))])
    return cases


# --- a client process ---------------------------------------------------------------------


def emit(*words):
    """Write one line of the client's report to the benchmark (stdout)."""
    print(*words, flush=True)


def wait_for_start(timeout_s):
    """Return True once the benchmark writes a line to stdin, False after `timeout_s`."""
    readable, _, _ = select.select([sys.stdin], [], [], max(timeout_s, 0.0))
    return bool(readable) and bool(sys.stdin.readline())


def call_case(client, case):
    """Make one call; return (seconds, None or what went wrong)."""
    started = time.perf_counter()
    try:
        response = client.call(SERVICE_TYPES[case.service], case.service, case.request,
                               CALL_DEADLINE_S, CALL_RETRIES)
    except ClientTimeout as error:
        return time.perf_counter() - started, f'no answer: {error}'
    return time.perf_counter() - started, case.wrong(response)


def run_client(index, calls, deadline_s):
    """Be client `index`: warm up, wait for the start, make `calls` calls, report; return 0."""
    deadline = time.monotonic() + deadline_s
    params = load_params()
    rng = np.random.default_rng([SEED, index])
    pools = case_pools(rng, params)
    warmup, cases = schedule(rng, pools, WARMUP_CALLS), schedule(rng, pools, calls)
    latencies, unanswered, wrong, errors, invalid = [], 0, 0, [], 0
    with RosClient(node_name=f'soak_client_{index}_{os.getpid()}') as client:
        for service in SERVICE_TYPES:
            client.find(service, [Kind.SERVICE], START_DEADLINE_S)
        for case in warmup:
            call_case(client, case)
        warmup_retries = client.resent_calls
        emit('ready')
        if not wait_for_start(deadline - time.monotonic()):
            return 1
        started = time.perf_counter()
        for done, case in enumerate(cases, start=1):
            if time.monotonic() >= deadline:
                break
            seconds, problem = call_case(client, case)
            invalid += case.code != 0
            if problem is None:
                latencies.append(seconds)
            else:
                unanswered += problem.startswith('no answer')
                wrong += not problem.startswith('no answer')
                if len(errors) < MAX_QUOTED_ERRORS:
                    errors.append(problem)
            if done % PROGRESS_EVERY == 0:
                emit('progress', done)
        elapsed = time.perf_counter() - started
        retries = client.resent_calls - warmup_retries
    emit('result', json.dumps({
        'client': index, 'calls': len(latencies) + unanswered + wrong, 'planned': calls,
        'invalid_requests': invalid, 'unanswered': unanswered, 'wrong': wrong,
        'failures': unanswered + wrong, 'retries': retries, 'warmup_retries': warmup_retries,
        'seconds': elapsed, 'errors': errors, 'latencies_s': latencies}))
    return 0


# --- the benchmark ------------------------------------------------------------------------


class Deadline:
    """The global deadline: every wait of the benchmark is bounded by what is left of it."""

    def __init__(self, seconds):
        self.end = time.monotonic() + seconds

    def left(self, cap=math.inf):
        """Return the seconds left, at most `cap`, never below 0."""
        return max(0.0, min(cap, self.end - time.monotonic()))


class ClientProcess:
    """A client process and what it reported so far (read by a thread of its own)."""

    def __init__(self, index, calls, deadline_s, logs):
        self.index = index
        self.planned = calls
        self.ready = threading.Event()
        self.done = 0
        self.result = None
        self.process = subprocess.Popen(
            [sys.executable, __file__, '--client', str(index), '--calls', str(calls),
             '--deadline', str(deadline_s)],
            env=node_environment(LOCALHOST), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=logs)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        # Ends at the end of the pipe: when the process exits.
        for line in self.process.stdout:
            word, _, rest = line.decode('utf-8', 'replace').strip().partition(' ')
            if word == 'ready':
                self.ready.set()
            elif word == 'progress':
                self.done = int(rest)
            elif word == 'result':
                self.result = json.loads(rest)

    def start(self):
        """Let the client start its calls."""
        self.process.stdin.write(b'go\n')
        self.process.stdin.flush()

    def finished(self, timeout_s):
        """Return True once the process ended and its report was read (within `timeout_s`)."""
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return False
        self._reader.join(timeout_s)
        return self.result is not None


def rss_mb(pid, key='VmRSS'):
    """Return a process's resident memory (VmRSS, or VmHWM: its peak) in MB (1e6 bytes)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith(f'{key}:'):
            value, unit = line.split()[1:3]
            assert unit == 'kB', line
            return int(value) * 1024 / MB
    raise RuntimeError(f'no {key} in /proc/{pid}/status')


class RssSampler:
    """Samples a process's VmRSS every RSS_SAMPLE_S until stopped."""

    def __init__(self, pid):
        self.pid = pid
        self.samples = []
        self._stop = threading.Event()
        self._started = time.perf_counter()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(RSS_SAMPLE_S):
            try:
                self.samples.append((time.perf_counter() - self._started, rss_mb(self.pid)))
            except (OSError, RuntimeError):
                return

    def stop(self):
        """Stop sampling; return [[seconds, MB], ...]."""
        self._stop.set()
        self._thread.join(RSS_SAMPLE_S * 4)
        return [[round(t, 2), round(mb, 3)] for t, mb in self.samples]


def goal_message(grid):
    """Return the goal of a brute-force search around the node's design."""
    return OptimiseDesign.Goal(method=OptimiseDesign.Goal.METHOD_BRUTE, step=[grid['step']],
                               n_min=[grid['n']], n_max=[grid['n']])


def expected_optimum(params):
    """Return the core's brute-force result on GOAL_GRID (what the completed goal must find)."""
    names = ('L1', 'L2', 'L3', 'alpha')
    centre = params.design.xi[[DESIGN_NAMES.index(name) for name in names]]
    grid = make_grid(names, params.design.xi, centre, GOAL_GRID['step'], GOAL_GRID['n'],
                     GOAL_GRID['n'])
    return optimise(Method.BRUTE, grid, params, load_optimise_config())


def optimum_problem(outcome, expected):
    """Return what is wrong with a completed goal's outcome, or None."""
    result = outcome.result
    if outcome.status_text != 'succeeded' or result.code != 0:
        return f'{outcome.status_text}, code {result.code}: {result.message}'
    xi = [getattr(result.outcome.design, name) for name in ('l1', 'l2', 'l3', 'l', 'alpha')]
    if not np.allclose(xi, expected.xi_full, rtol=0.0, atol=1e-12):
        return f'design {xi}, the core: {expected.xi_full.tolist()}'
    if not math.isclose(result.outcome.tau_max, expected.tau_max, rel_tol=RTOL):
        return f'tau_max {result.outcome.tau_max}, the core: {expected.tau_max}'
    return None


def wait_for_calls(clients, share, deadline):
    """Wait until `share` of all planned calls are done (or every client ended)."""
    planned = sum(client.planned for client in clients)
    while deadline.left() > 0.0:
        if (sum(client.done for client in clients) >= share * planned
                or all(client.process.poll() is not None for client in clients)):
            return
        time.sleep(0.01)


def run_goals(ros, clients, pid, expected, deadline):
    """Run one goal to its end and cancel another, in the middle of the calls; return rows."""
    rows = []
    for label, grid, share in (('completed', GOAL_GRID, GOAL_AT),
                               ('cancelled', CANCEL_GRID, CANCEL_AT)):
        wait_for_calls(clients, share, deadline)
        calls_before, rss_before = sum(c.done for c in clients), rss_mb(pid)
        feedback = []
        started = time.perf_counter()
        row = {'goal': label, 'designs': (2 * grid['n'] + 1) ** 4, 'step': grid['step']}
        try:
            handle = ros.send_goal(OptimiseDesign, ACTION_NAME, goal_message(grid),
                                   feedback.append, deadline.left(START_DEADLINE_S))
            if not handle.accepted:
                raise ClientTimeout('the goal was rejected')
            if label == 'completed':
                outcome = ros.goal_result(handle, deadline.left(GOAL_DEADLINE_S))
                row['problem'] = optimum_problem(outcome, expected)
            else:
                ros.spin_until(lambda: bool(feedback), deadline.left(CANCEL_AFTER_S))
                cancel_sent = time.perf_counter()
                outcome = ros.cancel_goal(handle, deadline.left(STOP_DEADLINE_S))
                row['cancel_to_result_s'] = time.perf_counter() - cancel_sent
                row['problem'] = (None if outcome.status_text == 'canceled'
                                  else f'{outcome.status_text} instead of canceled')
            row.update(status=outcome.status_text,
                       evaluations=int(outcome.result.outcome.evaluations))
        except ClientTimeout as error:
            row.update(status='no answer', problem=str(error))
        row.update(seconds=time.perf_counter() - started, feedback=len(feedback),
                   calls_during=sum(c.done for c in clients) - calls_before,
                   rss_before_mb=rss_before, rss_after_mb=rss_mb(pid))
        rows.append(row)
        print(f'  goal {label}: {row["status"]} in {row["seconds"]:.2f} s, '
              f'{row["calls_during"]} calls meanwhile', file=sys.stderr)
    return rows


def request_burst(ros, qos, wait_s=BURST_DEADLINE_S):
    """Send BURST_REQUESTS solve_igm requests at once; return (answered, seconds to all).

    A response lost (rclpy's default client queue drops some) is waited for wait_s (s).
    """
    client = ros.node.create_client(SolveIGM, f'{ros.namespace}/solve_igm', qos_profile=qos)
    try:
        ros.wait_until(client.service_is_ready, wait_s)
        started = time.perf_counter()
        futures = [client.call_async(SolveIGM.Request(x=-0.5, y=0.2 + 0.01 * index))
                   for index in range(BURST_REQUESTS)]
        ros.spin_until(lambda: all(future.done() for future in futures), wait_s)
        seconds = time.perf_counter() - started
        answered = sum(future.done() and future.result().code == 0 for future in futures)
        return answered, seconds
    finally:
        ros.node.destroy_client(client)


def goal_burst(ros, wait_s=BURST_DEADLINE_S):
    """Send BURST_GOALS goals at once and cancel the first; return what came back.

    Each of its waits lasts at most wait_s (s).
    """
    action = ActionClient(ros.node, OptimiseDesign, f'{ros.namespace}/{ACTION_NAME}',
                          goal_service_qos_profile=SERVICE_QOS,
                          result_service_qos_profile=SERVICE_QOS,
                          cancel_service_qos_profile=SERVICE_QOS)
    try:
        ros.wait_until(action.server_is_ready, wait_s)
        started = time.perf_counter()
        goals = [action.send_goal_async(OptimiseDesign.Goal(**BURST_LONG_GOAL))]
        goals += [action.send_goal_async(OptimiseDesign.Goal(**BURST_SHORT_GOAL))
                  for _ in range(BURST_GOALS - 1)]
        ros.spin_until(goals[0].done, wait_s)
        cancel = goals[0].result().cancel_goal_async() if goals[0].done() else None
        ros.spin_until(lambda: all(goal.done() for goal in goals)
                       and (cancel is None or cancel.done()), wait_s)
        seconds = time.perf_counter() - started
        handles = [goal.result() for goal in goals if goal.done()]
        accepted = [handle for handle in handles if handle.accepted]
        results = [handle.get_result_async() for handle in accepted]
        ros.spin_until(lambda: all(result.done() for result in results), wait_s)
        return {'responses': len(handles), 'accepted': len(accepted),
                'rejected': len(handles) - len(accepted),
                'results': sum(result.done() for result in results),
                'cancel_replied': cancel is not None and cancel.done(),
                'seconds_to_all_responses': seconds}
    finally:
        action.destroy()


def run_bursts(ros, count=BURST_ROUNDS, wait_s=BURST_DEADLINE_S):
    """Run `count` rounds of each burst (waits of wait_s, s); return the bursts table's rows."""
    rows = {'requests (deep client queue)': [], 'requests (default client queue 10)': [],
            'goals': []}
    for _ in range(count):
        rows['requests (deep client queue)'].append(request_burst(ros, SERVICE_QOS, wait_s))
        rows['requests (default client queue 10)'].append(
            request_burst(ros, QoSProfile(depth=DEFAULT_CLIENT_DEPTH), wait_s))
        rows['goals'].append(goal_burst(ros, wait_s))
    return {
        'rounds': count,
        'requests': {name: {'sent': BURST_REQUESTS * count,
                            'answered': sum(answered for answered, _ in rounds),
                            'max_seconds': max(seconds for _, seconds in rounds)}
                     for name, rounds in rows.items() if name != 'goals'},
        'goals': {'sent': BURST_GOALS * count,
                  'responses': sum(row['responses'] for row in rows['goals']),
                  'accepted': sum(row['accepted'] for row in rows['goals']),
                  'rejected': sum(row['rejected'] for row in rows['goals']),
                  'results': sum(row['results'] for row in rows['goals']),
                  'cancels_replied': sum(row['cancel_replied'] for row in rows['goals']),
                  'cancels_sent': count,
                  'max_seconds': max(row['seconds_to_all_responses'] for row in rows['goals'])},
    }


def burst_lines(bursts):
    """Return the bursts table as lines."""
    lines = ['', f'Bursts after the load ({bursts["rounds"]} rounds each)',
             f'  {"burst":<58}{"sent":>6}{"answered":>10}{"max s":>8}']
    for name, row in bursts['requests'].items():
        lines.append(f'  {f"{BURST_REQUESTS} solve_igm at once, " + name:<58}{row["sent"]:>6}'
                     f'{row["answered"]:>10}{row["max_seconds"]:>8.2f}')
    goals = bursts['goals']
    lines.append(f'  {f"{BURST_GOALS} goals at once + a cancel":<58}{goals["sent"]:>6}'
                 f'{goals["responses"]:>10}{goals["max_seconds"]:>8.2f}')
    lines.append(f'    accepted {goals["accepted"]} (results {goals["results"]}), rejected at '
                 f'goal time {goals["rejected"]}, cancels replied {goals["cancels_replied"]} of '
                 f'{goals["cancels_sent"]}')
    return lines


def latency_stats(latencies_s):
    """Return the median, p99 and maximum of call times, in ms (NaN if none)."""
    if not latencies_s:
        return {'median_ms': math.nan, 'p99_ms': math.nan, 'max_ms': math.nan}
    values = np.asarray(latencies_s) * 1e3
    return {'median_ms': float(np.median(values)), 'p99_ms': float(np.percentile(values, 99)),
            'max_ms': float(np.max(values))}


def client_rows(results):
    """Return one row per client and the total row (latencies over every call)."""
    keys = ('calls', 'planned', 'invalid_requests', 'unanswered', 'wrong', 'failures',
            'retries')
    rows = []
    for result in results:
        row = {'client': result['client'], **{key: result[key] for key in keys},
               'seconds': result['seconds'], 'errors': result['errors']}
        rows.append({**row, **latency_stats(result['latencies_s'])})
    total = {key: sum(row[key] for row in rows) for key in keys}
    total['calls_per_s'] = total['calls'] / max(max(r['seconds'] for r in rows), 1e-9)
    total.update(latency_stats([t for result in results for t in result['latencies_s']]))
    return rows, total


def format_table(rows, total, goals, rss):
    """Return the tables as text."""
    head = (f'  {"client":<8}{"calls":>7}{"invalid":>9}{"failures":>10}{"no answer":>11}'
            f'{"wrong":>7}{"retries":>9}{"median":>9}{"p99":>9}{"max":>9}')

    def line(name, row):
        return (f'  {name:<8}{row["calls"]:>7}{row["invalid_requests"]:>9}'
                f'{row["failures"]:>10}{row["unanswered"]:>11}{row["wrong"]:>7}'
                f'{row["retries"]:>9}{row["median_ms"]:>9.3f}{row["p99_ms"]:>9.3f}'
                f'{row["max_ms"]:>9.2f}')

    lines = ['Service calls against the bring-up (latency per call, the retries included, ms)',
             head] + [line(str(row['client']), row) for row in rows] + [line('total', total)]
    lines += [f'  {total["calls_per_s"]:.0f} calls/s in all', '',
              'Optimisation goals during the calls',
              f'  {"goal":<11}{"designs":>9}{"status":>12}{"seconds":>9}{"calls meanwhile":>17}'
              f'{"cancel -> result (s)":>22}']
    for goal in goals:
        cancel = goal.get('cancel_to_result_s')
        lines.append(f'  {goal["goal"]:<11}{goal["designs"]:>9}{goal["status"]:>12}'
                     f'{goal["seconds"]:>9.2f}{goal["calls_during"]:>17}'
                     f'{"" if cancel is None else f"{cancel:.3f}":>22}')
    lines += ['', f'Bring-up resident memory (VmRSS, MB): {rss["up_mb"]:.1f} once serving, '
              f'{rss["start_mb"]:.1f} after the warm-up, {rss["end_mb"]:.1f} at the end '
              f'({rss["growth_mb"]:+.2f}), peak {rss["peak_mb"]:.1f}']
    return '\n'.join(lines)


def soak(args, expected, logs, deadline):
    """Start the bring-up and the clients, run the calls and the goals; return the results."""
    bringup = subprocess.Popen(CLI + ['bringup'], env=node_environment(LOCALHOST),
                               stdout=logs, stderr=subprocess.STDOUT)
    clients, sampler = [], None
    results = {}
    try:
        with RosClient() as ros:
            ros.find(ACTION_NAME, [Kind.ACTION], deadline.left(START_DEADLINE_S))
            for service in SERVICE_TYPES:
                ros.find(service, [Kind.SERVICE], deadline.left(START_DEADLINE_S))
            results['rss_up_mb'] = rss_mb(bringup.pid)
            client_deadline_s = deadline.left() - 2 * STOP_DEADLINE_S
            clients = [ClientProcess(index, args.calls, client_deadline_s, logs)
                       for index in range(args.clients)]
            for client in clients:
                if not client.ready.wait(deadline.left(START_DEADLINE_S)):
                    raise RuntimeError(f'client {client.index} did not get ready')
            results['rss_start_mb'] = rss_mb(bringup.pid)
            sampler = RssSampler(bringup.pid)
            started = time.perf_counter()
            for client in clients:
                client.start()
            print(f'  {args.clients} clients x {args.calls} calls started', file=sys.stderr)
            results['goals'] = run_goals(ros, clients, bringup.pid, expected, deadline)
            complete = all(client.finished(deadline.left()) for client in clients)
            results['calls_seconds'] = time.perf_counter() - started
            results['rss_end_mb'] = rss_mb(bringup.pid)
            results['rss_peak_mb'] = rss_mb(bringup.pid, 'VmHWM')
            results['rss_samples'] = sampler.stop()
            results['complete'] = complete and deadline.left() > 0.0
            results['bursts'] = run_bursts(ros, args.burst_rounds, args.burst_wait)
    finally:
        if sampler is not None:
            sampler.stop()
        results['client_exit_codes'] = stop_processes(
            [client.process for client in clients], STOP_DEADLINE_S)
        results['bringup_exit_code'] = stop_processes([bringup], STOP_DEADLINE_S,
                                                      signal.SIGINT)[0]
    results['client_results'] = [client.result for client in clients if client.result]
    return results


def summary(args, soaked, total_s):
    """Return the JSON results and the exit code (0: every call and goal right, clean stop)."""
    rows, total = client_rows(soaked['client_results'])
    rss = {'up_mb': soaked['rss_up_mb'], 'start_mb': soaked['rss_start_mb'],
           'end_mb': soaked['rss_end_mb'],
           'growth_mb': soaked['rss_end_mb'] - soaked['rss_start_mb'],
           'peak_mb': soaked['rss_peak_mb'], 'samples': soaked['rss_samples']}
    goals = soaked['goals']
    problems = [f'client {row["client"]}: {error}' for row in rows for error in row['errors']]
    problems += [f'goal {goal["goal"]}: {goal["problem"]}' for goal in goals if goal['problem']]
    bursts = soaked['bursts']
    deep = bursts['requests']['requests (deep client queue)']
    if deep['answered'] != deep['sent']:
        problems.append(f'bursts: {deep["answered"]} of {deep["sent"]} requests answered')
    if (bursts['goals']['responses'] != bursts['goals']['sent']
            or bursts['goals']['cancels_replied'] != bursts['goals']['cancels_sent']):
        problems.append(f'bursts: goals {bursts["goals"]}')
    if not soaked['complete'] or total['calls'] != args.clients * args.calls:
        problems.append(f'incomplete: {total["calls"]} of {args.clients * args.calls} calls '
                        'within the deadline')
    codes = soaked['client_exit_codes'] + [soaked['bringup_exit_code']]
    if any(code != 0 for code in codes):
        problems.append(f'exit codes {codes} (clients, then the bring-up)')
    # The memory target is for a run of TARGET_CALLS calls; a shorter one says little.
    targets = {'failures': 0, 'rss_growth_mb': TARGET_RSS_GROWTH_MB, 'over_calls': TARGET_CALLS,
               'failures_met': total['failures'] == 0,
               'rss_met': (rss['growth_mb'] < TARGET_RSS_GROWTH_MB
                           if total['calls'] >= TARGET_CALLS else None)}
    results = {
        'machine': {'python': platform.python_version(), 'processor': platform.machine(),
                    'cpus': os.cpu_count()},
        'settings': {'clients': args.clients, 'calls_per_client': args.calls,
                     'warmup_calls': WARMUP_CALLS, 'call_deadline_s': CALL_DEADLINE_S,
                     'retries': CALL_RETRIES, 'invalid_share': INVALID_SHARE,
                     'service_mix': SERVICE_MIX, 'deadline_s': args.deadline},
        'clients': rows, 'total': total, 'goals': goals, 'rss': rss, 'targets': targets,
        'bursts': bursts,
        'complete': soaked['complete'], 'client_exit_codes': soaked['client_exit_codes'],
        'bringup_exit_code': soaked['bringup_exit_code'], 'problems': problems,
        'calls_seconds': soaked['calls_seconds'], 'total_seconds': total_s,
    }
    return results, (0 if not problems else 1)


def main():
    """Run the benchmark (or, with --client, one client); print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--calls', type=int, default=DEFAULT_CALLS,
                        help=f'calls per client (default {DEFAULT_CALLS})')
    parser.add_argument('--clients', type=int, default=DEFAULT_CLIENTS,
                        help=f'client processes (default {DEFAULT_CLIENTS})')
    parser.add_argument('--deadline', type=float, default=DEFAULT_DEADLINE_S,
                        help=f'the whole run at most this long (s, default '
                             f'{DEFAULT_DEADLINE_S:g})')
    parser.add_argument('--results', type=Path, default=RESULTS,
                        help='where the JSON results go (default bench/results/soak.json)')
    parser.add_argument('--burst-rounds', type=int, default=BURST_ROUNDS,
                        help=f'rounds of each burst after the load (default {BURST_ROUNDS})')
    parser.add_argument('--burst-wait', type=float, default=BURST_DEADLINE_S,
                        help='how long a burst waits for its answers (s, default '
                             f'{BURST_DEADLINE_S:g}; a response lost by the default queue '
                             'costs a round that long)')
    parser.add_argument('--client', type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not (args.calls >= 1 and args.clients >= 1 and args.burst_rounds >= 1
            and 0.0 < args.deadline < math.inf and 0.0 < args.burst_wait < math.inf):
        parser.error('--calls, --clients and --burst-rounds take a positive count, '
                     '--deadline and --burst-wait a positive time')
    if args.client is not None:
        return run_client(args.client, args.calls, args.deadline)
    started = time.perf_counter()
    deadline = Deadline(args.deadline)
    os.environ[DISCOVERY_VARIABLE] = LOCALHOST
    # Other nodes of the machine cannot answer for the benchmark's in a domain of its own.
    os.environ[DOMAIN_VARIABLE] = str(private_domain_id())
    # Computed before the load starts: what the completed goal must find.
    expected = expected_optimum(load_params())
    args.results.parent.mkdir(parents=True, exist_ok=True)
    log_path = args.results.with_suffix('.log')
    with open(log_path, 'wb') as logs:
        soaked = soak(args, expected, logs, deadline)
    results, code = summary(args, soaked, time.perf_counter() - started)
    print(format_table(results['clients'], results['total'], results['goals'], results['rss']))
    print('\n'.join(burst_lines(results['bursts'])))
    rss_met = results['targets']['rss_met']
    print(f'\nTargets: 0 failed calls after retries: '
          f'{"met" if results["targets"]["failures_met"] else "MISSED"}; RSS growth below '
          f'{TARGET_RSS_GROWTH_MB:g} MB over {TARGET_CALLS} calls: '
          f'{"not measured (fewer calls)" if rss_met is None else "met" if rss_met else "MISSED"}')
    print(f'Exit codes: clients {results["client_exit_codes"]}, bring-up '
          f'{results["bringup_exit_code"]} (0: a clean stop on SIGINT)')
    for problem in results['problems']:
        print(f'PROBLEM: {problem}')
    print(f'Total benchmark time: {results["total_seconds"]:.1f} s')
    args.results.write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    print(f'Wrote {args.results} (process logs: {log_path})')
    return code


if __name__ == '__main__':
    sys.exit(main())
