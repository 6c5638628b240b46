"""The firmware tick's stages pass frozen records, and its per-joint views of the parameter and
state vectors follow the layouts (codegen/tick_state.py over codegen/ftc_tick.py's layouts):
every entry is read at its offset, written back at it, and a layout entry the records do not
know (or the other way round) stops the generation with one line naming the declaration."""
from __future__ import annotations

import dataclasses

import pytest
import sympy as sp

from codegen import control_laws, ftc_tick, sensor_ftc, tick_state

N = 3


def vector(name: str, layout: list[dict]) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"{name}_0:{layout[-1]['offset'] + layout[-1]['size']}"))


def test_joint_views_read_every_entry_at_its_offset_and_pack_writes_it_back():
    states = ftc_tick.state_layout(N)
    s = vector("s", states)
    memories = [tick_state.joint_memory(s, states, i) for i in range(N)]
    assert memories[1].encoders.backup.count == s[next(e["offset"] for e in states if e["name"] == "cntb") + 1]
    assert memories[2].baseline == s[next(e["offset"] for e in states if e["name"] == "base") + 2]
    law = tick_state.law_state(s, states, control_laws.state_layout(N))
    assert tick_state.pack_state(states, memories, law, control_laws.state_layout(N)) == s

    params = ftc_tick.param_layout(N)
    p = vector("p", params)
    view = tick_state.joint_params(p, params, 2, N, sp.Symbol("dt"))
    offset = {e["name"]: e["offset"] for e in params}
    assert view.thr_disagree == p[offset["thr_disagree"] + 2]
    assert view.persistence == p[offset["persistence"]]          # a flag: one value for all joints
    assert view.observer_gains.l2 == p[offset["obs_l2"] + 2]


def test_a_layout_entry_without_a_record_field_is_one_line():
    states = ftc_tick.state_layout(N)
    s = vector("s", states)
    with pytest.raises(ValueError, match=r"^codegen/ftc_tick.py STATE: no entry 'cntb'"):
        tick_state.joint_memory(s, [e for e in states if e["name"] != "cntb"], 0)
    memories = [tick_state.joint_memory(s, states, i) for i in range(N)]
    extra = states + [{"name": "spare", "offset": 999, "size": N}]
    with pytest.raises(ValueError, match=r"^codegen/ftc_tick.py STATE: entry 'spare' has no field"):
        tick_state.pack_state(extra, memories, sp.zeros(3 * N, 1), control_laws.state_layout(N))
    params = ftc_tick.param_layout(N)
    with pytest.raises(ValueError, match=r"^codegen/ftc_tick.py param_layout: no entry 'range_jump' \(codegen/tick_state.py TICK_JOINT_PARAMS\)"):
        tick_state.joint_params(vector("p", params), [e for e in params if e["name"] != "range_jump"], 0, N, 1)


@pytest.mark.parametrize("record", [sensor_ftc.EncoderReading, sensor_ftc.Residuals, sensor_ftc.Verdict,
                                    sensor_ftc.Isolation, sensor_ftc.Estimate, sensor_ftc.Feedback,
                                    sensor_ftc.JointSensing, tick_state.JointParams, tick_state.JointMemory,
                                    tick_state.EncoderMemory, tick_state.Pair,
                                    ftc_tick.ObserverModel])
def test_stage_records_are_frozen(record):
    value = record(*([0] * len(dataclasses.fields(record))))
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(value, dataclasses.fields(record)[0].name, 1)
