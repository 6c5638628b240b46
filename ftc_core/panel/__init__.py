"""`ftc panel`: the paper's LabVIEW front panel, in the browser (Dash/Plotly, served offline).

form      the page's fields <-> a scenario table; the TOML the panel saves
runner    a set-up through scenario.load / scenario.run / metrics.compute
figures   the Plotly figures of a run
layout    the page
models    the robots it offers (the generated models the loader finds)
app       the Dash app and its callbacks; serve()
"""
