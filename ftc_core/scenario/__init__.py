"""Scenarios: one TOML file per result of the paper -> a validated Scenario -> simulated runs.

`load(name_or_path)` checks the whole file before anything is simulated and raises
ScenarioError (an ftc_input.InputError: where, field, message) whose text is one line, e.g.
    scenarios/bad.toml: faults[0]: field 'joint': unknown joint 'elbw' (joints: waist, ...)
`run(scenario)` simulates every variant (.running).

File layout (scenarios/fig10.toml is a commented example):
    title, robot, duration, dt (servo period), friction, loop, focus        .schema
    [controller]  bandwidth, threshold, adapt_f, adapt_rho, gamma_rho, friction_comp, sensor_ftc
    [sensing]     counts_per_degree, noise_std, velocity_noise_std, seed
    [reference]   <joint> = {type = "hold" | "move" | "sinusoid" | "waypoints", ...}; others hold 0
    [[faults]]    type = "actuator" | "sensor", joint, kind, t0, magnitude, ... (optional id)  .faults
    [[variants]]  label, faults (true | false | [ids]), loop, friction, adapt_f, adapt_rho,
                  friction_comp, sensor_ftc -- each overrides the base configuration  .variants
    [[claims]]    text, variant, joint, metric, versus, min | max | equals | never, baseline,
                  checks (the paper's statement it tests), known_issue
    [paper]       figure, shows, differences
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from . import schema
from .faults import KIND_FIELDS, Fault, kinds_help, parse_fault_spec, read_fault
from .running import DIVERGENCE_MARGIN, Run, controller_gains, divergence, robot_for, run, run_variant
from .schema import LOOPS, MAX_TICKS, Scenario, ScenarioError, builtin_names, resolve
from .variants import COMPARE_KEYS, Variant, compare_variants, read_claims, read_variant

__all__ = ["COMPARE_KEYS", "DIVERGENCE_MARGIN", "Fault", "KIND_FIELDS", "LOOPS", "MAX_TICKS", "Run",
           "Scenario", "ScenarioError", "Variant", "builtin_names", "compare_variants", "controller_gains",
           "divergence", "kinds_help", "load", "parse_fault_spec", "resolve", "robot_for", "run",
           "run_variant"]


def load(name_or_path, *, extra_faults: Sequence[str] = (), compare: Sequence[str] = (),
         replace_faults: bool = False, generated: Sequence[Path] = ()) -> Scenario:
    """Load and validate a scenario: the whole file is checked before anything is simulated.

    Parameters
    ----------
    name_or_path : str or path
        A built-in scenario's name (`ftc list`) or a scenario file.
    extra_faults : sequence of str, optional
        --fault specs (parse_fault_spec), added to every variant that injects faults.
    compare : sequence of str, optional
        --compare specs, whose product replaces the file's variants (compare_variants).
    replace_faults : bool, optional
        Drop the file's faults: only extra_faults run (in the variants that do not name file
        faults by id, which are dropped too).
    generated : sequence of path, optional
        Folders to look for the robot in (before $FTC_GENERATED and the built-in models).

    Returns
    -------
    Scenario
        Any of extra_faults, compare or replace_faults makes its claims unchecked.

    Raises
    ------
    ScenarioError
        One line naming the file and the field.
    """
    path = resolve(name_or_path)
    top = schema.read(path)
    where = top.where
    title = top.text("title")
    robot, model, manifest = schema.robot(top, path, generated)
    joints = tuple(j["name"] for j in manifest["joints"])
    limits = {k: np.array([j[k] for j in manifest["joints"]]) for k in ("q_min", "q_max", "qd_max", "tau_max")}
    duration, dt = schema.run_size(top)
    ctl, bandwidth, threshold, gamma_rho = schema.controller(top, len(joints))
    base = {"loop": top.text("loop", "tick", LOOPS), "friction": top.boolean("friction", True),
            "adapt_f": ctl.boolean("adapt_f", True), "adapt_rho": ctl.boolean("adapt_rho", False),
            "friction_comp": ctl.boolean("friction_comp", True), "sensor_ftc": ctl.boolean("sensor_ftc", True),
            "paper_ftc": ctl.boolean("paper_ftc", False)}
    references = schema.references(top, joints, limits, duration, dt)

    def fault(data, place, default_id, cli=False):
        return read_fault(data, place, joints, limits["tau_max"], duration, dt, default_id, cli)

    faults = [fault(t, f"{where}: faults[{k}]", f"fault{k}") for k, t in enumerate(top.tables("faults", []))]
    if replace_faults:
        if not extra_faults:
            raise ScenarioError("--replace-faults", None, "needs at least one --fault")
        faults = []
    for k, spec in enumerate(extra_faults):
        if spec in extra_faults[:k]:
            raise ScenarioError(f"--fault {spec!r}", None, "given twice")
    given = {spec: fault(parse_fault_spec(spec), f"--fault {spec!r}", f"cli{k}", cli=True)
             for k, spec in enumerate(extra_faults)}
    faults += given.values()
    ids = [f.id for f in faults]
    if len(set(ids)) != len(ids):
        top.fail("faults", f"duplicate id {next(i for i in ids if ids.count(i) > 1)!r}")

    if compare:
        variants = tuple(read_variant(t, f"--compare {' '.join(compare)}", base, faults, explicit=True)
                         for t in compare_variants(compare))
    else:
        raw = top.tables("variants", [{"label": "base"}])
        if not raw:
            top.fail("variants", "must be a non-empty array of tables ([[variants]])")
        variants = tuple(read_variant(t, f"{where}: variants[{k}]", base, faults) for k, t in enumerate(raw)
                         if not (replace_faults and isinstance(t.get("faults"), list)))   # named faults gone
        if not variants:
            raise ScenarioError("--replace-faults", None, f"every variant of {where} names its own faults: "
                                                          "give the variants with --compare")
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        top.fail("variants", f"duplicate label {next(l for l in labels if labels.count(l) > 1)!r}")
    for spec, f in given.items():
        if not any(f in v.faults for v in variants):
            why = ("--replace-faults dropped the variants that name file faults; give variants with --compare"
                   if replace_faults else "sensor faults need a variant with loop = 'tick' that injects faults")
            raise ScenarioError(f"--fault {spec!r}", None, f"no variant of this scenario injects it ({why})")

    return Scenario(
        name=path.stem, path=path, title=title, robot=robot, model=model, joints=joints, tau_max=limits["tau_max"],
        duration=duration, dt=dt, references=references, focus=schema.focus(top, joints, references, faults),
        bandwidth=bandwidth, threshold=threshold, gamma_rho=gamma_rho, sensing=schema.sensing(top),
        faults=tuple(faults), variants=variants, claims=read_claims(top, joints, None if compare else labels),
        paper=schema.paper(top), modified=bool(extra_faults or compare))
