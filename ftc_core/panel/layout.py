"""The front panel's page: the set-up on the left (as the paper's LabVIEW panel: reference,
faults, configuration), the run's figures and metrics on the right.

Every input of the set-up is listed once, in FORM (form key -> component id and property);
the callbacks read the form through it.
"""
from __future__ import annotations

from dash import dash_table, dcc, html

from .figures import FIGURES
from .form import (CHOICES, CONTROLLER_FIELDS, FAULT_KINDS, REFERENCE_COLUMNS, SENSING_FIELDS, SWITCHES,
                   TOP_FIELDS, VARIANT_COLUMNS, fault_columns)

FORM = {"title": ("title", "value"), "robot": ("robot", "value"), "loop": ("loop", "value"),
        "switches": ("switches", "value"), "focus": ("focus", "value"),
        **{k: (f"field-{k}", "value") for k in TOP_FIELDS + CONTROLLER_FIELDS + SENSING_FIELDS},
        "reference": ("reference", "data"), "faults": ("faults", "data"), "variants": ("variants", "data"),
        "extras": ("extras", "data")}

UNITS = {"duration": "s", "dt": "s (servo period)", "bandwidth": "rad/s (one, or one per joint)",
         "threshold": "rad (one, or one per joint)", "gamma_rho": "", "counts_per_degree": "per degree",
         "noise_std": "rad", "velocity_noise_std": "rad/s", "seed": ""}
SWITCH_LABELS = {"friction": "friction in the plant", "friction_comp": "friction compensation",
                 "adapt_f": "adapt_f (additive fault)", "adapt_rho": "adapt_rho (loss of effectiveness)",
                 "sensor_ftc": "sensor FTC (isolation, switching)"}
METRIC_COLUMNS = (("rms_error_before", "RMS e before"), ("rms_error_after", "RMS e after"),
                  ("max_error_after", "max e after"), ("recovery_time", "recovery"),
                  ("detection_delay", "detection"), ("isolation_delay", "isolation"),
                  ("isolated_encoder", "isolated"), ("false_alarms", "false alarms"),
                  ("fault_estimate_rms_error", "RMS f̂ - f"), ("peak_torque", "peak τ"),
                  ("rms_torque", "RMS τ"), ("saturation_time", "saturated"))
CLAIM_COLUMNS = ("status", "text", "variant", "joint", "metric", "value")

BOX = {"border": "1px solid #ccc", "borderRadius": "4px", "padding": "6px 8px", "marginBottom": "8px"}
CELL = {"fontFamily": "monospace", "fontSize": "12px", "padding": "2px 4px", "minWidth": "50px"}
HEAD = {"fontWeight": "bold", "backgroundColor": "#eee"}


def _field(key: str) -> html.Div:
    return html.Div([html.Label(key, htmlFor=f"field-{key}", style={"width": "150px", "display": "inline-block"}),
                     dcc.Input(id=f"field-{key}", type="text", placeholder="default", debounce=False,
                               style={"width": "170px"}),
                     html.Span(" " + UNITS.get(key, ""), style={"color": "#666", "fontSize": "12px"})])


FAULT_CHOICE_COLUMNS = ("type", "joint", "encoder", "kind", "growth")   # their choices: fault_dropdowns


def _table(id_: str, columns, choices: dict, *, editable_first=True, deletable=True, conditional=(),
           choice_columns=()):
    cols = [{"id": c, "name": c, "presentation": "dropdown" if c in choices or c in choice_columns else "input",
             "editable": editable_first or k > 0} for k, c in enumerate(columns)]
    return dash_table.DataTable(
        id=id_, columns=cols, data=[], editable=True, row_deletable=deletable,
        dropdown=dropdowns(choices),
        dropdown_conditional=list(conditional), style_table={"overflowX": "auto"}, style_cell=CELL,
        style_header=HEAD, css=[{"selector": ".Select-menu-outer", "rule": "display: block !important"}])


def dropdowns(options: dict) -> dict:
    return {c: {"options": [{"label": o, "value": o} for o in opts], "clearable": True}
            for c, opts in options.items()}


def fault_dropdowns(joints) -> dict:
    """The fault table's choices (its joints are the robot's)."""
    return dropdowns({"type": CHOICES["fault type"], "joint": tuple(joints), "encoder": CHOICES["encoder"],
                      "growth": CHOICES["growth"]})


def _kind_conditional():
    """The kind column's choices per fault type: the registered kinds (form.FAULT_KINDS)."""
    return [{"if": {"column_id": "kind", "filter_query": f'{{type}} eq "{kind_of}"'},
             "options": [{"label": o, "value": o} for o in registry.names()], "clearable": True}
            for kind_of, registry in FAULT_KINDS.items()]


def setup_column(robots, scenarios) -> html.Div:
    return html.Div(style={"width": "600px", "flex": "none", "paddingRight": "10px"}, children=[
        html.H2("ftc front panel", style={"margin": "4px 0"}),
        html.Div(style=BOX, children=[
            html.Label("robot ", htmlFor="robot"),
            dcc.Dropdown(id="robot", options=robots, clearable=False, style={"width": "180px",
                                                                               "display": "inline-block"}),
            html.Label(" scenario ", htmlFor="scenario"),
            dcc.Dropdown(id="scenario", options=scenarios, clearable=False,
                         style={"width": "120px", "display": "inline-block"}),
            html.Button("Load", id="load", n_clicks=0),
            dcc.Upload(id="upload", children=html.Button("Open a file…"), accept=".toml",
                       style={"display": "inline-block", "marginLeft": "6px"}),
            html.Div([html.Label("title ", htmlFor="title"),
                      dcc.Input(id="title", type="text", style={"width": "480px"})])]),
        html.Div(style=BOX, children=[html.B("run"), *(_field(k) for k in TOP_FIELDS),
                                      html.Div([html.Label("focus joints ", htmlFor="focus"),
                                                dcc.Dropdown(id="focus", multi=True, placeholder="the faulted and "
                                                             "moving joints")])]),
        html.Div(style=BOX, children=[
            html.B("configuration (the variants below override it)"),
            dcc.RadioItems(id="loop", options=[{"label": " tick (firmware: two encoders, observers)",
                                                "value": "tick"},
                                               {"label": " controller (measured velocity, no observer)",
                                                "value": "controller"}], value="tick"),
            dcc.Checklist(id="switches", options=[{"label": " " + SWITCH_LABELS[k], "value": k} for k in SWITCHES],
                          value=[], inline=False),
            *(_field(k) for k in CONTROLLER_FIELDS)]),
        html.Div(style=BOX, children=[html.B("sensing"), *(_field(k) for k in SENSING_FIELDS)]),
        html.Div(style=BOX, children=[
            html.B("reference per joint (blank type: hold 0)"),
            _table("reference", REFERENCE_COLUMNS, {"type": CHOICES["reference type"]}, editable_first=False,
                   deletable=False)]),
        html.Div(style=BOX, children=[
            html.B("faults"), " ", html.Button("+ actuator fault", id="add-actuator", n_clicks=0),
            html.Button("+ sensor fault", id="add-sensor", n_clicks=0),
            _table("faults", fault_columns(), {}, conditional=_kind_conditional(),
                   choice_columns=FAULT_CHOICE_COLUMNS)]),
        html.Div(style=BOX, children=[
            html.B("variants (overlaid; blank: the configuration's)"), " ",
            html.Button("+ variant", id="add-variant", n_clicks=0),
            html.Button("ftc / no ftc / fault-free", id="preset-variants", n_clicks=0),
            _table("variants", VARIANT_COLUMNS, {"loop": ("tick", "controller"),
                                                 **{k: CHOICES["switch"] for k in VARIANT_COLUMNS[3:]}})]),
        html.Div(id="claims-note", style={"fontSize": "12px", "color": "#555"}),
        dcc.Store(id="extras", data={}),
    ])


def results_column() -> html.Div:
    return html.Div(style={"flex": "1", "minWidth": "0"}, children=[
        html.Div(style={**BOX, "position": "sticky", "top": "0", "background": "white", "zIndex": 10}, children=[
            html.Button("Run", id="run", n_clicks=0, style={"fontSize": "18px", "padding": "4px 24px"}),
            html.Button("Save scenario", id="save", n_clicks=0, style={"marginLeft": "8px"}),
            html.Button("Download plots and CSVs", id="results", n_clicks=0, style={"marginLeft": "8px"}),
            dcc.Download(id="save-file"), dcc.Download(id="results-file"),
            html.Span(id="status", style={"marginLeft": "12px", "color": "#555"}),
            html.Div(id="message", role="alert", style={"color": "#a00", "fontWeight": "bold", "whiteSpace": "pre-wrap"}),
            html.Div(id="run-token", style={"display": "none"}),
            html.Div(id="run-cpu", style={"display": "none"})]),
        html.Div(style=BOX, children=[
            html.B("metrics"),
            dash_table.DataTable(id="metrics", columns=[{"id": "variant", "name": "variant"},
                                                        {"id": "joint", "name": "joint"}]
                                 + [{"id": k, "name": name} for k, name in METRIC_COLUMNS],
                                 data=[], style_cell=CELL, style_header=HEAD, style_table={"overflowX": "auto"}),
            html.B("claims"),
            dash_table.DataTable(id="claims", columns=[{"id": k, "name": k} for k in CLAIM_COLUMNS], data=[],
                                 style_cell={**CELL, "whiteSpace": "normal", "textAlign": "left"},
                                 style_header=HEAD,
                                 style_data_conditional=[
                                     {"if": {"filter_query": '{status} eq "FAILS"'}, "color": "#a00"},
                                     {"if": {"filter_query": '{status} eq "holds"'}, "color": "#070"}])]),
        *(dcc.Graph(id=f"fig-{name}", config={"displaylogo": False, "toImageButtonOptions": {"filename": name}})
          for name in FIGURES),
    ])


def page(robots, scenarios) -> html.Div:
    return html.Div(style={"display": "flex", "fontFamily": "sans-serif", "fontSize": "14px"},
                    children=[setup_column(robots, scenarios), results_column()])
