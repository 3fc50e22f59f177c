"""The live console in a real browser (headless Chromium of the Debian packages, driven by
Playwright) against a live graph of its own ROS domain: the page loads with no console error
and fetches nothing from the network; the scope shows and exports the values the controller
published (compared with a subscriber of this test); the "reference" button runs the move to
its success; a bad goal shows the graph's rejection reason; the boards' reset answers; a
screenshot for the README (docs/console.png)."""
import json
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.request

import numpy as np
import pytest

from umis_control.model import tool_pose
from conftest import ros_test_env

pytestmark = pytest.mark.graph

playwright_api = pytest.importorskip('playwright.sync_api')
CHROMIUM = '/usr/bin/chromium'
CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                 '--disable-component-update', '--disable-sync', '--no-first-run']
BIN = os.path.dirname(sys.executable)
HERE = os.path.dirname(os.path.abspath(__file__))
SCREENSHOT = os.path.join(os.path.dirname(HERE), 'docs', 'console.png')
TIMEOUT = 150.0            # s: the whole move on the shared machine, with a margin

if not os.path.exists(CHROMIUM):
    if os.environ.get('UMIS_REQUIRE_BROWSER'):        # CI (.ci/run): installed by `make browser`
        raise RuntimeError(f'{CHROMIUM} missing: `make browser` installs it')
    pytest.skip(f'{CHROMIUM} missing (apt-get install -y chromium chromium-driver)',
                allow_module_level=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _wait(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            got = predicate()
        except playwright_api.Error:      # the page reloaded under the locator: look again
            got = None
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')


def _click_until(locator, predicate, what, tries=4, wait=10.0):
    """Click until ``predicate()`` holds: on a starved machine (load 15+ on 2 cores) a page's
    click event has been seen to vanish on its way to the server now and then."""
    for _ in range(tries):
        locator.click()
        try:
            return _wait(predicate, wait, what)
        except AssertionError:
            pass
    raise AssertionError(f'{what}: nothing after {tries} clicks')


class Recorder:
    """This test's own subscriber: every message of the controller's topics, by stamp."""

    def __init__(self, node, topics):
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        self.topics = topics
        self.error, self.measured, self.statuses = {}, {}, []
        self.lock = threading.Lock()
        node.create_subscription(JointState, topics.CONTROLLER_TRACKING_ERROR,
                                 lambda m: self._take(self.error, m, m.position), topics.OBSERVED_QOS)
        node.create_subscription(JointState, topics.CONTROLLER_JOINT_STATES,
                                 lambda m: self._take(self.measured, m, m.position), topics.OBSERVED_QOS)
        node.create_subscription(DiagnosticArray, topics.TRAJECTORY_STATUS, self._status,
                                 topics.STATUS_QOS)

    def _take(self, store, msg, values):
        with self.lock:
            store[self.topics.stamp_to_ns(msg.header.stamp)] = np.array(values)

    def _status(self, msg):
        with self.lock:
            for st in msg.status:
                self.statuses.append(dict({kv.key: kv.value for kv in st.values},
                                          t=self.topics.stamp_to_ns(msg.header.stamp) * 1e-9))


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    from playwright.sync_api import sync_playwright
    from umis_control.launcher import GraphOptions, started_graph
    from umis_control.model import load_description, load_model
    description = load_description()
    start = description.pose('reference_start')
    env = ros_test_env()
    port = _free_port()
    tmp = tmp_path_factory.mktemp('console')
    log = open(tmp / 'console.log', 'w')
    # the console first: it sees the graph from its first cycle
    console = subprocess.Popen([os.path.join(BIN, 'umis'), 'console', '--port', str(port),
                                '--window', '10'], env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f'http://127.0.0.1:{port}/'
    stop = threading.Event()
    try:
        def serving():
            try:
                return urllib.request.urlopen(url + 'scope.csv?signals=e1', timeout=20).status == 200
            except OSError:
                assert console.poll() is None, (tmp / 'console.log').read_text()[-3000:]
                return False
        _wait(serving, 60, 'the console to serve its page')
        options = GraphOptions(initial_positions=tuple(start), log_dir=str(tmp / 'graph'))
        with started_graph(options, env, node_name='console_test') as (graph, monitor, _):
            recorder = Recorder(monitor.node, monitor.topics)
            monitor.wait_for_graph(graph)

            def spin():
                while not stop.is_set():
                    monitor.executor.spin_once(timeout_sec=0.05)
            spinner = threading.Thread(target=spin, daemon=True)
            spinner.start()
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={'width': 1600, 'height': 1150})
                messages, outside = [], []
                page.on('console', lambda m: messages.append((m.type, m.text)))
                page.on('pageerror', lambda e: messages.append(('pageerror', str(e))))

                def route(r):
                    if r.request.url.startswith(f'http://127.0.0.1:{port}/') or \
                            r.request.url.startswith(f'ws://127.0.0.1:{port}/'):
                        r.continue_()
                    else:                      # offline: nothing but the console's own server
                        outside.append(r.request.url)
                        r.abort()
                page.route('**/*', route)
                page.goto(url)
                page.set_default_timeout(30_000)
                yield dict(page=page, url=url, port=port, graph=graph, monitor=monitor,
                           recorder=recorder, messages=messages, outside=outside,
                           description=description, log=tmp / 'console.log',
                           model=load_model())
                browser.close()
            stop.set()
            spinner.join(timeout=5)
    finally:
        stop.set()
        if console.poll() is None:
            console.terminate()
            try:
                console.wait(timeout=15)
            except subprocess.TimeoutExpired:
                console.kill()
                console.wait(timeout=10)
        log.close()


def _scope_series(page):
    """The scope's series as the browser's ECharts instance holds them: {id: [[t, v], ...]}."""
    return page.evaluate("""() => {
        const el = document.querySelector('.umis-scope');
        const opt = getElement(el).chart.getOption();
        const out = {};
        for (const s of opt.series) out[s.id] = s.data;
        return out;
    }""")


def _goal_row(page, goal_text):
    rows = page.locator('.umis-goals tbody tr')
    for i in range(rows.count()):
        cells = rows.nth(i).locator('td').all_inner_texts()
        if len(cells) == 4 and goal_text in cells[1]:
            return cells
    return None


def test_page_loads_without_errors_and_offline(live):
    page = live['page']
    # every node of the graph shows as present in the status table
    def all_present():
        text = page.locator('.umis-status').inner_text()
        rows = [line.split('\t') for line in text.splitlines()[1:]]
        return len(rows) >= 9 and all(r[1] == 'true' for r in rows if len(r) > 1)
    _wait(all_present, 30, 'every node present in the status table')
    text = page.locator('.umis-status').inner_text()
    for node in ['plant', 'controller', 'trajectory'] + [f'joint_board_{a}' for a in range(1, 7)]:
        assert node in text
    assert 'OK' in text              # the boards' and the plant's diagnostics came in
    errors = [m for m in live['messages'] if m[0] in ('error', 'pageerror')]
    assert errors == []
    assert live['outside'] == []     # no CDN, no network: everything from the console's server


def test_reference_button_runs_the_move_to_success(live):
    page, rec = live['page'], live['recorder']
    _click_until(page.locator('.umis-move-reference'), lambda: _goal_row(page, 'move reference'),
                 'the reference goal sent', wait=20.0)
    try:
        cells = _wait(lambda: (c := _goal_row(page, 'move reference')) and c[2] in
                      ('succeeded', 'aborted', 'rejected') and c, TIMEOUT, 'the reference move to end')
    except AssertionError as exc:
        raise AssertionError(f'{exc}; goals: {page.locator(".umis-goals").inner_text()!r}; '
                             f'events: {page.locator(".umis-log").inner_text()!r}; graph statuses: '
                             f'{rec.statuses[-5:]}; graph at {live["monitor"].last_measured_time} s') from None
    assert cells[2] == 'succeeded', cells
    # the graph itself said so, for the goal the console sent
    with rec.lock:
        states = [s.get('state') for s in rec.statuses if s.get('goal_id', '').startswith(
            ('named:reference', cells[0]))]
    assert 'succeeded' in states and 'accepted' in states
    # the tool read-out: the pose the controller published at the read-out's instant
    model = live['model']

    def readout():
        text = page.locator('.umis-pose-measured').inner_text()
        if 'x y z' not in text:
            return None
        xyz = [float(v) for v in text.split('=')[1].split('m')[0].split()]
        return float(text.split('t =')[1].split('s')[0]), xyz
    t, xyz = _wait(readout, 10, 'the tool read-out')
    with rec.lock:
        q = rec.measured.get(int(round(t * 1e9)))
    assert q is not None
    assert xyz == pytest.approx(tool_pose(model, q)[:3, 3], abs=6e-5)     # 4 decimals shown
    # once the console has caught up with the move's end: 20 cm along -X of pose (3.90)
    with rec.lock:
        end = max(s['t'] for s in rec.statuses if s.get('state') == 'succeeded')
    t, xyz = _wait(lambda: (r := readout()) and r[0] >= end and r, 120, 'the read-out of the end')
    assert xyz == pytest.approx([-0.789, 0.028, 0.639], abs=2e-3)


def test_screenshot_for_the_readme(live, tmp_path):
    """The page as a picture; UMIS_UPDATE_SCREENSHOT=1 writes it to docs/console.png (the
    README's), else to the test's folder (a test run leaves the repository unchanged)."""
    from PIL import Image
    page = live['page']
    time.sleep(1.0)                  # the scope's last redraw after the move
    path = SCREENSHOT if os.environ.get('UMIS_UPDATE_SCREENSHOT') else str(tmp_path / 'console.png')
    os.makedirs(os.path.dirname(path), exist_ok=True)
    page.screenshot(path=path, full_page=True)
    img = Image.open(path).convert('RGB')
    assert img.width >= 1400 and img.height >= 900
    small = np.asarray(img.resize((img.width // 4, img.height // 4)))
    assert len(np.unique(small.reshape(-1, 3), axis=0)) > 200      # not a blank page
    box = page.locator('.umis-scope').bounding_box()                # the scope holds curves
    scope = np.asarray(img.crop((box['x'], box['y'], box['x'] + box['width'],
                                 box['y'] + box['height'])))
    coloured = (scope.max(axis=2).astype(int) - scope.min(axis=2)) > 60
    assert coloured.mean() > 0.002


def test_scope_shows_the_published_values(live):
    page, rec = live['page'], live['recorder']
    pause = page.locator('.umis-pause')
    # freeze the plot; the buffer keeps filling
    _click_until(pause, lambda: pause.inner_text().lower() == 'resume', 'the pause button')
    time.sleep(1.0)
    before = page.locator('.umis-buffer').inner_text()
    series = _scope_series(page)
    time.sleep(1.5)
    assert _scope_series(page) == series            # paused: the plot stands still ...
    assert page.locator('.umis-buffer').inner_text() != before   # ... the buffer does not
    assert sorted(series) == [f'e{a}' for a in range(1, 7)]        # the default six channels
    n = len(series['e1'])
    assert 300 <= n <= 500                          # a 10 s window, at most --max-points drawn
    with rec.lock:
        error = dict(rec.error)
    for a in range(1, 7):
        pts = series[f'e{a}']
        times = [p[0] for p in pts]
        assert times == sorted(times)
        for t, v in pts:
            t_ns = int(round(t * 1e9))
            assert t_ns in error, f'e{a}: no tracking_error message at t = {t}'
            assert v == error[t_ns][a - 1]          # exactly the published double
    # the drawn samples are every k-th cycle of the window: a constant step of whole cycles
    steps = np.diff([int(round(p[0] * 1e9)) for p in series['e1']])
    assert len(set(steps.tolist())) == 1 and steps[0] % 2_500_000 == 0
    _click_until(pause, lambda: pause.inner_text().lower() == 'pause', 'the resume button')
    _wait(lambda: (e1 := _scope_series(page).get('e1')) and e1[-1] != series['e1'][-1], 20,
          'the plot to scroll on')


def test_csv_export_holds_every_cycle_with_the_published_values(live):
    page, rec = live['page'], live['recorder']
    with urllib.request.urlopen(live['url'] + 'scope.csv', timeout=10) as r:
        text = r.read().decode()
    lines = text.strip().splitlines()
    header = lines[0].split(',')
    assert header[:2] == ['t_s', 'q1'] and 'e6' in header and header[-3:] == ['x', 'y', 'z']
    data = np.array([[float(v) for v in line.split(',')] for line in lines[1:]])
    t_ns = np.round(data[:, 0] * 1e9).astype(np.int64)
    assert len(t_ns) > 2000                           # the whole move's cycles
    assert set(np.diff(t_ns).tolist()) == {2_500_000}  # every 400 Hz cycle, none dropped
    with rec.lock:
        error, measured = dict(rec.error), dict(rec.measured)
    ie, iq = header.index('e1'), header.index('q1')
    iqd = header.index('q_d1')
    checked = 0
    for row, t in zip(data, t_ns):
        if t in error and t in measured:
            assert list(row[ie:ie + 6]) == list(error[t])
            assert list(row[iq:iq + 6]) == list(measured[t])
            assert np.allclose(row[iqd:iqd + 6], measured[t] + error[t], rtol=0, atol=1e-15)
            checked += 1
    assert checked > 0.9 * len(t_ns)
    # the page's button downloads the same buffer
    seen = []
    page.on('request', lambda r: seen.append(('request', r.url)))
    page.on('requestfailed', lambda r: seen.append(('failed', r.url, r.failure)))
    page.context.on('page', lambda p: seen.append(('page', p.url)))
    try:
        for attempt in range(3):
            try:
                with page.expect_download(timeout=20_000) as dl:
                    page.locator('.umis-export').click()
                break
            except playwright_api.TimeoutError:
                if attempt == 2:
                    raise
        path = dl.value.path()
    except playwright_api.Error as exc:
        raise AssertionError(f'{exc}; seen {seen}; console log: {live["log"].read_text()[-3000:]}') from None
    with open(path) as f:
        downloaded = f.read().splitlines()
    assert downloaded[0] == lines[0] and len(downloaded) >= len(lines) - 1


def test_bad_goal_shows_its_reason(live):
    page, rec = live['page'], live['recorder']
    # a malformed field: the console's own message, naming the field; nothing sent
    page.locator('.umis-joint-goal input').fill('1 2 3')
    _click_until(page.locator('.umis-send-joints'), lambda: 'expected 6 numbers, got 3' in
                 page.locator('.umis-goal-error').inner_text(), 'the field error')
    assert _goal_row(page, 'joints [1 2 3]') is None
    # a goal outside the joint limits: the graph rejects it, the page shows the graph's reason
    page.locator('.umis-joint-goal input').fill('9 9 9 9 9 9')
    _click_until(page.locator('.umis-send-joints'), lambda: _goal_row(page, 'joints [9 9 9 9 9 9]'),
                 'the joint goal sent')
    cells = _wait(lambda: (c := _goal_row(page, 'joints [9 9 9 9 9 9]')) and c[2] in
                  ('rejected', 'aborted', 'succeeded') and c, 60, 'the rejection')
    assert cells[2] == 'rejected'
    with rec.lock:
        reasons = [s.get('reason', '') for s in rec.statuses if s.get('state') == 'rejected']
    assert cells[3] and cells[3] in reasons


def test_reset_boards_answers(live):
    from std_srvs.srv import Trigger
    page, monitor = live['page'], live['monitor']
    # a drive fault on board 3 (the drill's service), then the page's reset clears it
    client = monitor.node.create_client(Trigger, '/umis/joint_board_3/inject_fault')
    assert client.wait_for_service(timeout_sec=10)
    future = client.call_async(Trigger.Request())
    _wait(future.done, 20, 'the fault drill')
    assert future.result().success, future.result().message
    _wait(lambda: 'ERROR' in page.locator('.umis-status').inner_text(), 20, 'the fault in the status')
    _click_until(page.locator('.umis-reset'), lambda: 'reset joint_board_' in
                 page.locator('.umis-log').inner_text(), 'the reset calls')
    _wait(lambda: all(f'reset joint_board_{a}:' in page.locator('.umis-log').inner_text()
                      for a in range(1, 7)), 20, 'every board to answer the reset')
    log = page.locator('.umis-log').inner_text()
    assert 'reset joint_board_3: ok' in log
    assert 'reset joint_board_1: refused' in log            # not in fault: nothing to reset
