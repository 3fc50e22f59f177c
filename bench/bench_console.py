"""The console's added CPU per controller cycle: the reference move on the lockstep graph,
without the console, with it alone (its ROS side: no page open) and with its page open in
headless Chromium, alternated.

    python bench/bench_console.py [--runs 3]

CPU is user + system time from /proc of every process of the graph, of the console and of the
browser, over the move (goal sent to 'succeeded'), divided by the controller cycles of that
interval (sim time / 2.5 ms); the page's redraws are paced by the wall clock, so its share is
also given per wall second. Prints the medians of the runs and the ratio of the graph plus
console to the graph alone, measured in the same run of this script.
"""
import argparse
import os
import socket
import statistics
import subprocess
import sys
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'tests'))
from conftest import ros_test_env  # noqa: E402

TICK = os.sysconf('SC_CLK_TCK')
CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                 '--disable-component-update', '--disable-sync', '--no-first-run']


def cpu_s(pid: int) -> float:
    """User + system CPU of a process and of its children it waited for (s)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return sum(int(v) for v in fields[11:15]) / TICK
    except OSError:
        return 0.0


def descendants(root: int) -> set:
    children = {}
    for d in os.listdir('/proc'):
        if d.isdigit():
            try:
                with open(f'/proc/{d}/stat') as f:
                    ppid = int(f.read().rsplit(')', 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(d))
            except OSError:
                pass
    out, todo = set(), [root]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def browser_pids(exclude) -> set:
    return {p for p in descendants(os.getpid()) - set(exclude)
            if 'chrom' in open(f'/proc/{p}/cmdline', 'rb').read().decode(errors='replace')}


def one_run(with_console: bool, env, with_page: bool = True) -> dict:
    from umis_control.launcher import GraphOptions, started_graph
    from umis_control.model import load_description
    start = load_description().pose('reference_start')
    console = browser = pw = None
    if with_console:
        with socket.socket() as s:
            s.bind(('127.0.0.1', 0))
            port = s.getsockname()[1]
        console = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), 'umis'),
                                    'console', '--port', str(port)], env=env,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        url = f'http://127.0.0.1:{port}/'
        for _ in range(300):
            try:
                urllib.request.urlopen(url + 'scope.csv?signals=e1', timeout=5)
                break
            except OSError:
                time.sleep(0.2)
    if with_console and with_page:
        from playwright.sync_api import sync_playwright
        pw = sync_playwright().start()
        browser = pw.chromium.launch(executable_path='/usr/bin/chromium', args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={'width': 1600, 'height': 1150})
        page.goto(url)
    try:
        with started_graph(GraphOptions(initial_positions=tuple(start)), env,
                           node_name='bench_console', record_signals=False) as (graph, mon, _):
            mon.wait_for_graph(graph)
            graph_pids = [p.pid for p in graph.procs.values()]
            extra = ([console.pid] if console else [])
            chrome = browser_pids(graph_pids + extra) if browser else set()

            def snapshot():
                return (sum(cpu_s(p) for p in graph_pids), sum(cpu_s(p) for p in extra),
                        sum(cpu_s(p) for p in chrome), mon.last_measured_time, time.monotonic())
            s0 = snapshot()
            rec = mon.run_goal(lambda: mon.send_named('reference'), 'reference', graph, settle=0.0)
            s1 = snapshot()
            assert rec.state == 'succeeded', rec.reason
    finally:
        if browser is not None:
            browser.close()
            pw.stop()
        if console is not None:
            console.terminate()
            console.wait(timeout=20)
    cycles = (s1[3] - s0[3]) / 0.0025
    return {'graph_us': 1e6 * (s1[0] - s0[0]) / cycles, 'console_us': 1e6 * (s1[1] - s0[1]) / cycles,
            'browser_us': 1e6 * (s1[2] - s0[2]) / cycles, 'cycles': cycles,
            'console_per_wall_s': (s1[1] - s0[1]) / (s1[4] - s0[4]),
            'rtf': (s1[3] - s0[3]) / (s1[4] - s0[4])}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    a = p.parse_args()
    env = ros_test_env()
    env.pop('PYTEST_CURRENT_TEST', None)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'ROS_LOCALHOST_ONLY', 'RMW_IMPLEMENTATION')})
    variants = {'without': (False, False), 'console only': (True, False), 'console + page': (True, True)}
    runs = {k: [] for k in variants}
    for i in range(a.runs):
        for label, (with_console, with_page) in variants.items():
            for attempt in range(3):    # a starved host may miss the start-up's 90 s: again
                try:
                    r = one_run(with_console, env, with_page)
                    break
                except Exception as exc:           # noqa: BLE001  (said, then retried)
                    print(f'run {i + 1} {label}: failed ({str(exc)[:200]}); again', flush=True)
            else:
                raise SystemExit(f'{label}: three failed starts in a row')
            runs[label].append(r)
            print(f'run {i + 1} {label}: graph {r["graph_us"]:.0f} us/cycle, console '
                  f'{r["console_us"]:.0f}, browser {r["browser_us"]:.0f} ({r["cycles"]:.0f} cycles, '
                  f'{r["rtf"]:.2f} x real time)', flush=True)
    fields = ('graph_us', 'console_us', 'browser_us', 'console_per_wall_s', 'rtf')
    med = {k: {f: statistics.median(r[f] for r in v) for f in fields} for k, v in runs.items()}
    base = med['without']['graph_us']
    print(f'\nmedian of {a.runs} runs, CPU per controller cycle (the reference move, lockstep):')
    print(f'  graph without the console:        {base:8.0f} us   ({med["without"]["rtf"]:.2f} x real time)')
    for label in ('console only', 'console + page'):
        m = med[label]
        print(f'  {label + ":":16s} graph {m["graph_us"]:6.0f} us, console {m["console_us"]:6.0f} us '
              f'({100 * m["console_per_wall_s"]:.0f}% of a core), browser {m["browser_us"]:6.0f} us; '
              f'(graph + console) / graph alone {(m["graph_us"] + m["console_us"]) / base:.3f} '
              f'({m["rtf"]:.2f} x real time)')


if __name__ == '__main__':
    main()
