"""The console's added CPU per controller cycle: the reference move on the lockstep graph,
without the console and with it (its page open in headless Chromium), alternated.

    python bench/bench_console.py [--runs 3]

CPU is user + system time from /proc of every process of the graph, of the console and of the
browser, over the move (goal sent to 'succeeded'), divided by the controller cycles of that
interval (sim time / 2.5 ms). Prints the medians of the runs and the ratio of the graph plus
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


def one_run(with_console: bool, env) -> dict:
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
                        sum(cpu_s(p) for p in chrome), mon.last_measured_time)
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
            'browser_us': 1e6 * (s1[2] - s0[2]) / cycles, 'cycles': cycles}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--runs', type=int, default=3)
    a = p.parse_args()
    env = ros_test_env()
    env.pop('PYTEST_CURRENT_TEST', None)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'ROS_LOCALHOST_ONLY', 'RMW_IMPLEMENTATION')})
    runs = {False: [], True: []}
    for i in range(a.runs):
        for with_console in (False, True):
            r = one_run(with_console, env)
            runs[with_console].append(r)
            print(f'run {i + 1} {"with" if with_console else "without"} console: '
                  f'graph {r["graph_us"]:.0f} us/cycle, console {r["console_us"]:.0f}, browser '
                  f'{r["browser_us"]:.0f} ({r["cycles"]:.0f} cycles)', flush=True)
    med = {k: {f: statistics.median(r[f] for r in v) for f in ('graph_us', 'console_us', 'browser_us')}
           for k, v in runs.items()}
    base = med[False]['graph_us']
    with_c = med[True]['graph_us'] + med[True]['console_us']
    print(f'\nmedian of {a.runs} runs, CPU per controller cycle (the reference move, lockstep):')
    print(f'  graph without the console:     {base:8.0f} us')
    print(f'  graph with the console:        {med[True]["graph_us"]:8.0f} us')
    print(f'  the console itself:            {med[True]["console_us"]:8.0f} us')
    print(f'  the browser showing the page:  {med[True]["browser_us"]:8.0f} us')
    print(f'  ratio (graph + console) / graph alone: {with_c / base:.3f}'
          f'  (with the browser: {(with_c + med[True]["browser_us"]) / base:.3f})')


if __name__ == '__main__':
    main()
