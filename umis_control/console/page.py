"""The console's web page (NiceGUI: its browser side, Vue, Quasar and ECharts, ships in its
wheel; nothing is fetched from the network).

Sections: the six-channel oscilloscope (one strip per channel, sim time on the x axis, a
window and a pause; every row stays in the buffer whatever the refresh), the arm drawn from the
model's forward kinematics (side view X-Z and top view X-Y), the tool pose read-out, the goals
(a button per named move of the config, a joint goal, a pose goal, stop, reset of the boards),
the status of every node and board, the goals sent and their states, and an event log.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from umis_control.model import forward_kinematics, pose_to_xyz_euler, tool_pose

from .core import (SCOPE_CHANNELS, GoalError, GoalTracker, ScopeBuffer, StatusBoard,
                   arm_points, default_selection, display_rows, make_goal)

__all__ = ['ConsoleSettings', 'serve']

DEFAULT_PORT = 8080          # the bridge (Foxglove) has 8765
# s a page's connection may be away (a starved machine, a laptop asleep) before the server
# forgets the page and the browser reloads it
RECONNECT_TIMEOUT = 30.0
# updates kept for a page that reconnects: a scope redraw is ~50 kB, NiceGUI's default 1000
MESSAGE_HISTORY = 50


@dataclass
class ConsoleSettings:
    port: int = DEFAULT_PORT
    config: str = ''
    window: float = 5.0          # s of sim time on the scope
    refresh: float = 0.2         # s of wall time between redraws of the scope (and the arm)
    buffer_seconds: float = 120.0
    max_points: int = 500        # per channel drawn (every k-th sample, never an average)


def _scope_options(buffer: ScopeBuffer, selection, window: float) -> dict:
    n = SCOPE_CHANNELS
    top, bottom, gap = 4.0, 6.0, 1.5
    h = (100.0 - top - bottom - gap * (n - 1)) / n
    grids, xs, ys, series = [], [], [], []
    for i, key in enumerate(selection):
        s = buffer.signal(key)
        grids.append({'left': 80, 'right': 20, 'top': f'{top + i * (h + gap):.2f}%',
                      'height': f'{h:.2f}%'})
        xs.append({'type': 'value', 'gridIndex': i, 'min': 0, 'max': window,
                   'axisLabel': {'show': i == n - 1, 'showMinLabel': False, 'showMaxLabel': False},
                   'name': 'sim time (s)' if i == n - 1 else '', 'nameLocation': 'middle',
                   'nameGap': 22})
        ys.append({'type': 'value', 'gridIndex': i, 'scale': True, 'splitNumber': 2,
                   'name': f'{s.key} ({s.unit})', 'nameLocation': 'middle', 'nameGap': 58,
                   'nameTextStyle': {'fontSize': 11}})
        series.append({'id': s.key, 'name': s.label, 'type': 'line', 'showSymbol': False,
                       'xAxisIndex': i, 'yAxisIndex': i, 'data': [], 'lineStyle': {'width': 1.2}})
    return {'animation': False, 'grid': grids, 'xAxis': xs, 'yAxis': ys, 'series': series,
            'tooltip': {'trigger': 'axis'}}


def _arm_options(reach: float) -> dict:
    r = float(reach)
    axes = []
    for i, (hname, vname) in enumerate((('X (m)', 'Z (m)'), ('X (m)', 'Y (m)'))):
        axes.append(({'type': 'value', 'gridIndex': i, 'min': -r, 'max': r, 'name': hname,
                      'nameLocation': 'middle', 'nameGap': 22},
                     {'type': 'value', 'gridIndex': i, 'min': -r, 'max': r, 'name': vname,
                      'nameLocation': 'middle', 'nameGap': 32}))
    return {'animation': False,
            'title': [{'text': 'side view (X-Z)', 'left': '12%', 'textStyle': {'fontSize': 12}},
                      {'text': 'top view (X-Y)', 'left': '62%', 'textStyle': {'fontSize': 12}}],
            'grid': [{'left': '8%', 'width': '38%', 'top': 30, 'bottom': 40},
                     {'left': '58%', 'width': '38%', 'top': 30, 'bottom': 40}],
            'xAxis': [a[0] for a in axes], 'yAxis': [a[1] for a in axes],
            'series': [{'id': 'side', 'type': 'line', 'xAxisIndex': 0, 'yAxisIndex': 0, 'data': [],
                        'symbolSize': 7, 'lineStyle': {'width': 4}},
                       {'id': 'top', 'type': 'line', 'xAxisIndex': 1, 'yAxisIndex': 1, 'data': [],
                        'symbolSize': 7, 'lineStyle': {'width': 4}},
                       {'id': 'tool_side', 'type': 'scatter', 'xAxisIndex': 0, 'yAxisIndex': 0,
                        'data': [], 'symbolSize': 12, 'itemStyle': {'color': '#d33'}},
                       {'id': 'tool_top', 'type': 'scatter', 'xAxisIndex': 1, 'yAxisIndex': 1,
                        'data': [], 'symbolSize': 12, 'itemStyle': {'color': '#d33'}}]}


def _fmt_vec(values, digits=4) -> str:
    return ' '.join(f'{v:.{digits}f}' for v in values)


class Console:
    """What every browser tab of the console shares: the model, the core, the ROS side."""

    def __init__(self, settings: ConsoleSettings, description, model, ros, buffer, board, tracker):
        self.settings = settings
        self.description, self.model = description, model
        self.ros, self.buffer, self.board, self.tracker = ros, buffer, board, tracker
        # the fields' defaults: the first move's start (the seed's pose (3.91) for UMIS)
        start = next((m.start for m in description.moves if m.start is not None),
                     description.poses[0][1] if description.poses else [0.0] * model.dof)
        pts = arm_points(forward_kinematics(model, np.array(start)))
        self.reach = math.ceil(12.5 * max(0.2, float(np.abs(pts).max()))) / 10.0   # m, 0.1 m steps
        self.default_joints = _fmt_vec(start)
        self.default_pose = _fmt_vec(pose_to_xyz_euler(tool_pose(model, np.array(start))))

    def build(self):
        from nicegui import ui
        s = self.settings
        state = {'selection': default_selection(self.model.dof), 'window': s.window,
                 'paused': False, 'event_count': 0}
        ui.page_title('UMIS console')
        with ui.header().classes('items-center py-1'):
            ui.label('UMIS console').classes('text-lg font-bold')
            graph_label = ui.label('').classes('text-sm umis-graph')
        with ui.row().classes('w-full no-wrap items-start'):
            # --- the oscilloscope ------------------------------------------------------
            with ui.card().classes('w-7/12'):
                with ui.row().classes('items-center w-full'):
                    ui.label('Oscilloscope').classes('font-bold')
                    window = ui.number('window (s)', value=s.window, min=0.05, max=s.buffer_seconds,
                                       step=0.5, format='%.2f').classes('w-24 umis-window')
                    pause = ui.button('pause').props('outline').classes('w-28 umis-pause')
                    export = ui.button('export CSV').classes('umis-export')
                options = {sig.key: f'{sig.key}: {sig.label}' for sig in self.buffer.signals}
                selects = []
                with ui.row().classes('w-full gap-1'):
                    for i in range(SCOPE_CHANNELS):
                        selects.append(ui.select(options, value=state['selection'][i],
                                                 label=f'channel {i + 1}')
                                       .classes(f'w-32 umis-channel-{i + 1}').props('dense'))
                scope = ui.echart(_scope_options(self.buffer, state['selection'], s.window)) \
                    .classes('w-full umis-scope').style('height: 560px')
                # below the plot: a text that changes width must not move the controls above
                buffer_label = ui.label('').classes('text-xs umis-buffer')
            # --- the arm, the pose, the goals ----------------------------------------------
            with ui.column().classes('w-5/12'):
                with ui.card().classes('w-full'):
                    ui.label('Arm (forward kinematics of the measured joints)').classes('font-bold')
                    arm = ui.echart(_arm_options(self.reach)).classes('w-full umis-arm') \
                        .style('height: 300px')
                    pose_measured = ui.label('').classes('font-mono text-sm umis-pose-measured')
                    pose_desired = ui.label('').classes('font-mono text-sm umis-pose-desired')
                    joints_label = ui.label('').classes('font-mono text-sm umis-joints')
                with ui.card().classes('w-full'):
                    ui.label('Goals').classes('font-bold')
                    with ui.row().classes('gap-1'):
                        for m in self.description.moves:
                            ui.button(m.name, on_click=lambda m=m: self._send(
                                'move', m.name, None, goal_error)).props('no-caps') \
                                .classes(f'umis-move-{m.name}')
                    with ui.row().classes('w-full items-end no-wrap'):
                        joints_in = ui.input(f'joint goal q1..q{self.model.dof} (rad)',
                                             value=self.default_joints) \
                            .classes('grow umis-joint-goal')
                        joints_t = ui.input('duration (s)', value='4.0').classes('w-20 umis-joint-duration')
                        ui.button('send joints', on_click=lambda: self._send(
                            'joints', joints_in.value, joints_t.value, goal_error)) \
                            .classes('umis-send-joints')
                    with ui.row().classes('w-full items-end no-wrap'):
                        pose_in = ui.input('pose goal x y z phi theta psi (m, rad)',
                                           value=self.default_pose).classes('grow umis-pose-goal')
                        pose_t = ui.input('duration (s)', value='').classes('w-20 umis-pose-duration')
                        ui.button('send pose', on_click=lambda: self._send(
                            'pose', pose_in.value, pose_t.value, goal_error)).classes('umis-send-pose')
                    with ui.row():
                        ui.button('stop', color='red', on_click=lambda: self._send(
                            'stop', None, None, goal_error)).classes('umis-stop')
                        ui.button('reset boards', color='orange',
                                  on_click=self._reset).classes('umis-reset')
                    goal_error = ui.label('').classes('text-red-700 text-sm umis-goal-error')
                    goals = ui.table(columns=[{'name': k, 'label': k, 'field': k, 'align': 'left'}
                                              for k in ('goal_id', 'goal', 'state', 'reason')],
                                     rows=[], row_key='goal_id').classes('w-full umis-goals') \
                        .props('dense flat')
        with ui.row().classes('w-full no-wrap items-start'):
            with ui.card().classes('w-7/12'):
                ui.label('Status of every node and board').classes('font-bold')
                status = ui.table(columns=[{'name': k, 'label': k, 'field': k, 'align': 'left'}
                                           for k in ('node', 'present', 'level', 'message')],
                                  rows=[], row_key='node').classes('w-full umis-status') \
                    .props('dense flat')
                controller_label = ui.label('').classes('text-sm umis-controller')
            with ui.card().classes('w-5/12'):
                ui.label('Events').classes('font-bold')
                log = ui.log(max_lines=200).classes('w-full h-48 umis-log')

        # --- behaviour ------------------------------------------------------------------------
        def set_selection(i, key):
            state['selection'][i] = key
            scope.options.update(_scope_options(self.buffer, state['selection'], state['window']))
            redraw_scope(force=True)
        for i, sel in enumerate(selects):
            sel.on_value_change(lambda e, i=i: set_selection(i, e.value))

        def set_window(e):
            try:
                w = float(e.value)
            except (TypeError, ValueError):
                return
            if math.isfinite(w) and w > 0:
                state['window'] = w
                redraw_scope(force=True)
        window.on_value_change(set_window)
        def toggle_pause():
            state['paused'] = not state['paused']
            pause.set_text('resume' if state['paused'] else 'pause')
            if not state['paused']:
                redraw_scope(force=True)
        pause.on_click(toggle_pause)

        def do_export():      # the browser fetches the whole buffer from /scope.csv
            ui.download.from_url('/scope.csv', 'umis_scope.csv', 'text/csv')
        export.on_click(do_export)

        def redraw_scope(force=False):
            if (state['paused'] or self.buffer.appended == state.get('drawn')) and not force:
                return                                 # paused, or nothing new since the last
            state['drawn'] = self.buffer.appended
            rows = display_rows(self.buffer.window(state['window']), s.max_points)
            if not len(rows):
                return
            end = float(rows[-1, 0])
            lo = max(0.0, end - state['window'])
            t = rows[:, 0]
            for i, key in enumerate(state['selection']):
                col = self.buffer.signal(key).column
                scope.options['series'][i]['data'] = np.column_stack([t, rows[:, col]]).tolist()
                scope.options['xAxis'][i]['min'] = lo
                scope.options['xAxis'][i]['max'] = max(end, lo + state['window'])
            scope.update()
            q = rows[-1, 1:1 + self.model.dof]
            pts = arm_points(forward_kinematics(self.model, q))
            arm.options['series'][0]['data'] = pts[:, [0, 2]].tolist()
            arm.options['series'][1]['data'] = pts[:, [0, 1]].tolist()
            arm.options['series'][2]['data'] = [pts[-1, [0, 2]].tolist()]
            arm.options['series'][3]['data'] = [pts[-1, [0, 1]].tolist()]
            arm.update()
            joints_label.set_text(f't = {end:.4f} s   q = [{_fmt_vec(q)}] rad')

        def redraw_status():
            buffer_label.set_text(f'buffer: {len(self.buffer)} cycles '
                                  f'({self.buffer.appended} received)'
                                  + ('; the plot is paused' if state['paused'] else ''))
            measured, desired = self.ros.tool_poses()
            for label, what, pose in ((pose_measured, 'measured', measured),
                                      (pose_desired, 'desired ', desired)):
                label.set_text(f'tool {what}: ' + ('-' if pose is None else
                               f'x y z = {_fmt_vec(pose[1:4])} m   phi theta psi = '
                               f'{_fmt_vec(pose[4:7])} rad   (t = {pose[0]:.4f} s)'))
            status.rows = self.board.rows()
            status.update()
            c = self.board.controller
            controller_label.set_text('controller: ' + ', '.join(
                f'{k} {c[k]}' for k in ('mode', 'law', 'gains', 'event', 'reason', 'goal_id')
                if c.get(k)) if c else 'controller: no status yet')
            goals.rows = [{'goal_id': g.goal_id, 'goal': g.label, 'state': g.state,
                           'reason': g.reason} for g in self.tracker.recent()]
            goals.update()
            protocol = self.ros.goal_protocol()
            graph_label.set_text(f'goals: {"goal protocol" if protocol == "json" else "older per-kind topics" if protocol else "no trajectory node"}')
            for seq, _, text in list(self.ros.events):
                if seq > state['event_count']:
                    log.push(text)
                    state['event_count'] = seq

        ui.timer(s.refresh, redraw_scope)
        ui.timer(0.5, redraw_status)

    def _send(self, kind, value, duration, error_label):
        from nicegui import ui
        try:
            goal = make_goal(kind, value, dof=self.model.dof, duration=duration,
                             moves=[m.name for m in self.description.moves])
            self.ros.send_goal(goal)
        except GoalError as exc:
            error_label.set_text(str(exc))
            ui.notify(str(exc), type='negative')
            self.ros.note(f'goal not sent: {exc}')
            return
        error_label.set_text('')

    def _reset(self):
        self.ros.reset_boards()


def serve(settings: ConsoleSettings, on_ready=None):
    """Start the ROS side and the page server on 127.0.0.1:port; returns at Ctrl-C."""
    from fastapi.responses import PlainTextResponse
    from nicegui import app, ui

    from umis_control.model import load_description
    from umis_control.model.robot import RobotModel
    from umis_control.graph_spec import GraphOptions, expected_node_names

    from .ros_side import ConsoleRos
    description = load_description(settings.config or None)
    model = RobotModel.from_description(description)
    rate = float(description.control.rate)
    buffer = ScopeBuffer(model.dof, capacity=max(2, int(settings.buffer_seconds * rate)))
    board = StatusBoard(expected_node_names(GraphOptions(config=settings.config)))
    tracker = GoalTracker()
    ros = ConsoleRos(description, buffer, board, tracker).start()
    console = Console(settings, description, model, ros, buffer, board, tracker)

    @ui.page('/')
    def index():
        console.build()

    @app.get('/scope.csv', response_class=PlainTextResponse)
    def scope_csv(signals: str = ''):
        """The scope's whole buffer (every cycle kept), t_s and the signals (default: all)."""
        keys = [k for k in signals.split(',') if k] or None
        try:
            return PlainTextResponse(buffer.csv(keys), media_type='text/csv')
        except KeyError as exc:
            return PlainTextResponse(str(exc).strip('"'), status_code=400)

    app.on_shutdown(ros.close)
    if on_ready is not None:
        app.on_startup(on_ready)
    # NiceGUI takes a process with PYTEST_CURRENT_TEST for its own screen tests and then
    # ignores the port asked for: a console started by a test is a console like any other
    os.environ.pop('PYTEST_CURRENT_TEST', None)
    try:
        ui.run(host='127.0.0.1', port=settings.port, reload=False, show=False,
               title='UMIS console', show_welcome_message=False, favicon='🦾',
               reconnect_timeout=RECONNECT_TIMEOUT, message_history_length=MESSAGE_HISTORY,
               uvicorn_logging_level='warning')
    finally:
        ros.close()
