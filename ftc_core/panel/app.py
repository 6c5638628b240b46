"""The front panel's Dash app: the callbacks between the page and the scenario machinery.

The callbacks keep no state on the server: each reads the set-up from the page it was
called from (layout.FORM) and answers that page only, so browser tabs do not interfere.  The
one shared thing, the loaded robot, is used by one simulation at a time (runner).
"""
from __future__ import annotations

import base64
import errno
import io
import socket
import tempfile
import time
import uuid
import zipfile
from pathlib import Path

import dash
from dash import Input, Output, State, ctx, dcc, no_update

from .. import report, scenario
from ..faults import ACTUATOR
from ..sensor_faults import SENSOR
from . import figures, form, layout, runner
from .models import joints_of, robots

PRESET_VARIANTS = [{"label": "ftc"}, {"label": "no ftc", "adapt_f": "false", "sensor_ftc": "false"},
                   {"label": "fault-free", "faults": "false"}]
NEW_FAULT = {"actuator": {"type": "actuator", "kind": ACTUATOR.names()[0], "t0": "5.0", "magnitude": "5.0"},
             "sensor": {"type": "sensor", "encoder": "primary", "kind": SENSOR.names()[0], "t0": "5.0",
                        "magnitude": "0.3"}}     # a new row: the first registered kind of each type
FORM_STATE = [State(cid, prop) for cid, prop in layout.FORM.values()]
FORM_OUTPUT = [Output(cid, prop) for cid, prop in layout.FORM.values()]


def base_configuration(robot: str) -> dict:
    """The loader's defaults (loop, friction and the controller switches), read back from the
    smallest scenario it accepts."""
    sc, _ = runner.validate({"title": "defaults", "robot": robot, "duration": 1.0})
    v = sc.variants[0]
    return {"loop": v.loop, "friction": v.friction, **v.flags}


def _form(values) -> dict:
    return dict(zip(layout.FORM, values))


def _fill(table: dict, name: str | None) -> list:
    """The page's fields of a scenario table, in FORM order.  Its robot must be one of
    generated/ (the page's choices); otherwise SetupError in the loader's words."""
    robot = table.get("robot")
    if robot not in robots():
        runner.validate(table, name)               # the loader's message on the robot (or before it)
        raise runner.SetupError(f"{runner.file_name(name)}: field 'robot': {robot!r} is not one of the "
                                f"panel's robots ({', '.join(robots())})")
    fields = form.form_fields(table, joints_of(robot), base_configuration(robot))
    fields["extras"]["name"] = name
    return [fields[k] for k in layout.FORM]


def metric_rows(result: dict, focus) -> list[dict]:
    rows = []
    for label, v in result["variants"].items():
        for joint in focus:
            rows.append({"variant": label, "joint": joint,
                         **{k: report.value(v, joint, k) for k, _ in layout.METRIC_COLUMNS}})
    return rows


def claim_rows(result: dict) -> list[dict]:
    return [{"status": report.status(c), "text": c["text"],
             "variant": c["variant"] + (f" / {c['versus']}" if "versus" in c else ""), "joint": c["joint"],
             "metric": c["metric"], "value": report.fmt(c["metric"], c["value"], "versus" in c)}
            for c in result["claims"]]


def blank_setup(robot: str) -> dict:
    """A set-up with no fault: every joint holds 0 (what --robot NAME opens on)."""
    return {"title": f"{robot}: new set-up", "robot": robot, "duration": 10.0, "variants": [{"label": "base"}]}


def create_app(start: str | None = "fig16", robot: str | None = None) -> dash.Dash:
    """The app, its page opened on the shipped scenario `start`, or with `robot` (and no
    start) on a blank set-up for that robot."""
    app = dash.Dash(__name__, title="ftc front panel", serve_locally=True, update_title=None)
    app.layout = layout.page(robots(), scenario.builtin_names())
    if start is None:
        table, start = blank_setup(robot or robots()[0]), None
    else:
        table = runner.read_file(scenario.resolve(start).read_text(), start)
    initial = _fill(table, start)
    for (cid, prop), value in zip(layout.FORM.values(), initial):
        setattr(find(app.layout, cid), prop, value)
    find(app.layout, "scenario").value = start or scenario.builtin_names()[0]
    find(app.layout, "faults").dropdown = layout.fault_dropdowns(joints_of(initial[1]))
    find(app.layout, "focus").options = joints_of(initial[1])

    @app.callback(*FORM_OUTPUT, Output("faults", "dropdown"), Output("focus", "options"),
                  Output("status", "children", allow_duplicate=True),
                  Output("message", "children", allow_duplicate=True),
                  Input("load", "n_clicks"), Input("upload", "contents"), Input("robot", "value"),
                  State("scenario", "value"), State("upload", "filename"), *FORM_STATE, prevent_initial_call=True)
    def load(_clicks, contents, robot, name, filename, *values):
        """Load a shipped scenario or an uploaded file into the page; a new robot: its joints."""
        try:
            if ctx.triggered_id == "robot":
                table = form.scenario_table({**_form(values), "robot": robot})
                fields, stem = _fill(table, _form(values)["extras"].get("name")), None
            elif ctx.triggered_id == "upload":
                text = base64.b64decode(contents.split(",", 1)[1]).decode()
                stem = Path(filename or "upload.toml").stem
                fields = _fill(runner.read_file(text, filename or "upload.toml"), stem)
            else:
                stem = name
                fields = _fill(runner.read_file(scenario.resolve(name).read_text(), name), name)
        except (runner.SetupError, scenario.ScenarioError, UnicodeDecodeError, ValueError) as error:
            return *([no_update] * len(FORM_OUTPUT)), no_update, no_update, no_update, str(error).splitlines()[0]
        joints = joints_of(fields[1])
        note = f"loaded {runner.file_name(stem)}" if stem else f"robot {fields[1]}: joints {', '.join(joints)}"
        return *fields, layout.fault_dropdowns(joints), joints, note, ""

    @app.callback(Output("faults", "data"), Input("add-actuator", "n_clicks"), Input("add-sensor", "n_clicks"),
                  State("faults", "data"), State("robot", "value"), prevent_initial_call=True)
    def add_fault(_a, _s, rows, robot):
        kind = "actuator" if ctx.triggered_id == "add-actuator" else "sensor"
        return (rows or []) + [{**NEW_FAULT[kind], "joint": joints_of(robot)[0]}]

    @app.callback(Output("variants", "data"), Input("add-variant", "n_clicks"),
                  Input("preset-variants", "n_clicks"), State("variants", "data"), prevent_initial_call=True)
    def set_variants(_add, _preset, rows):
        if ctx.triggered_id == "preset-variants":
            return [dict(v) for v in PRESET_VARIANTS]
        return (rows or []) + [{"label": f"variant {len(rows or []) + 1}"}]

    @app.callback(Output("claims-note", "children"), Input("extras", "data"), Input("variants", "data"))
    def claims_note(extras, rows):
        claims = (extras or {}).get("claims", [])
        if not claims:
            return ""
        kept = len(form.kept_claims(claims, rows or []))
        return (f"{kept} of the {len(claims)} claims of {extras.get('name')} are checked "
                "(a claim is kept while the variants it names are in the set-up)")

    @app.callback(*(Output(f"fig-{n}", "figure") for n in figures.FIGURES), Output("metrics", "data"),
                  Output("claims", "data"), Output("status", "children"), Output("run-token", "children"),
                  Output("run-cpu", "children"), Output("message", "children", allow_duplicate=True),
                  Input("run", "n_clicks"), *FORM_STATE, prevent_initial_call=True)
    def run(clicks, *values):
        """Run the set-up: the figures, the tables, and the run's token and CPU seconds (this
        thread's and the simulating threads': a figure that does not grow with the machine's
        load, unlike wall time)."""
        cpu = time.thread_time()
        fields = _form(values)
        try:
            outcome = runner.evaluate(form.scenario_table(fields), fields["extras"].get("name"), every_joint=False)
        except runner.SetupError as error:
            return *([no_update] * (len(figures.FIGURES) + 5)), str(error)
        token = f"run{clicks}-{uuid.uuid4().hex[:8]}"
        figs = figures.all_figures(outcome, token)
        sc, s = outcome.scenario, outcome.seconds
        status = (f"{len(outcome.runs)} variants × {sc.duration:g} s: validated in {s['validate']:.2f} s, "
                  f"simulated in {s['simulate']:.2f} s, measured in {s['metrics']:.2f} s")
        focus = [sc.joints[j] for j in sc.focus]
        rows, claims = metric_rows(outcome.metrics, focus), claim_rows(outcome.metrics)
        cpu = time.thread_time() - cpu + outcome.workers_cpu
        return (*(figs[n] for n in figures.FIGURES), rows, claims, f"{status}; {cpu:.2f} s CPU", token,
                f"{cpu:.4f}", "")

    @app.callback(Output("save-file", "data"), Output("message", "children", allow_duplicate=True),
                  Input("save", "n_clicks"), *FORM_STATE, prevent_initial_call=True)
    def save(_clicks, *values):
        fields = _form(values)
        try:
            sc, text = runner.validate(form.scenario_table(fields), fields["extras"].get("name"))
        except runner.SetupError as error:
            return no_update, str(error)
        return dcc.send_string(text, sc.path.name), ""

    @app.callback(Output("results-file", "data"), Output("message", "children", allow_duplicate=True),
                  Input("results", "n_clicks"), *FORM_STATE, prevent_initial_call=True)
    def results(_clicks, *values):
        """What `ftc run` writes (metrics.json, traces.csv, each plot as PNG and CSV) and the
        scenario file, zipped."""
        fields = _form(values)
        try:
            outcome = runner.evaluate(form.scenario_table(fields), fields["extras"].get("name"))
        except runner.SetupError as error:
            return no_update, str(error)
        buffer = io.BytesIO()
        with tempfile.TemporaryDirectory(prefix="ftc-panel-") as folder:
            report.write_run(outcome.scenario, Path(folder), traces=True)
            (Path(folder) / outcome.scenario.path.name).write_text(outcome.toml)
            with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
                for path in sorted(Path(folder).iterdir()):
                    archive.write(path, path.name)
        return dcc.send_bytes(buffer.getvalue(), f"{outcome.scenario.path.stem}-results.zip"), ""

    return app


def find(root, cid: str):
    """The component `cid` of a layout tree."""
    stack = [root]
    while stack:
        node = stack.pop()
        if getattr(node, "id", None) == cid:
            return node
        children = getattr(node, "children", None)
        stack.extend(children if isinstance(children, list) else [children] if children is not None
                     and not isinstance(children, str) else [])
    raise KeyError(cid)


def check_address(host: str, port: int) -> None:
    """SetupError naming --host (or --port) if the server could not listen on host:port: a name
    that does not resolve, an address not of this machine, a port in use or reserved."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError) as error:
        why = getattr(error, "strerror", None) or error
        raise runner.SetupError(f"--host {host}: cannot resolve it: {why}") from None
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)      # as the server binds
        try:
            probe.bind(address)
        except OSError as error:
            option = f"--port {port}" if error.errno in (errno.EADDRINUSE, errno.EACCES) else f"--host {host}"
            raise runner.SetupError(f"{option}: cannot listen on {host}:{port}: {error.strerror or error}") from None


def serve(robot: str | None = None, host: str = "127.0.0.1", port: int = 8050, start: str | None = None) -> None:
    """Serve the panel until interrupted (bound to 127.0.0.1 unless asked otherwise).  The
    page opens on the shipped scenario `start`; with only `robot`, on a blank set-up for it;
    with neither, on fig16."""
    if robot is not None and robot not in robots():
        raise runner.SetupError(f"--robot: unknown robot {robot!r} (robots: {', '.join(robots())})")
    if start is not None:
        scenario.load(start)          # a bad file: the loader's one line (ScenarioError), as `ftc run` says it
    check_address(host, port)
    app = create_app(start or (None if robot else "fig16"), robot)
    runner.warm_up(find(app.layout, "robot").value)
    print(f"ftc panel: http://{host}:{port}/  (Ctrl-C stops it)", flush=True)
    app.run(host=host, port=port, debug=False)
