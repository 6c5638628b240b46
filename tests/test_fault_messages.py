"""The fault kinds' error messages are main's: bad --fault specs (the one validator that also
reads the files), bad fault objects and bad campaign classes give, word for word, the one-line
messages recorded from main (77c2e97) before the registry, in fault_errors_main.json."""
import json
from pathlib import Path

from ftc_core import scenario
from ftc_core.faults import ActuatorFault
from ftc_core.sensor_faults import SensorFault
from ftc_core.campaign import spec

SPECS = ["actuator:elbow:abrupt:t=2:mag=500", "actuator:elbow:loe:t=2:mag=1.0", "actuator:elbow:loe:t=2:mag=1.5",
         "actuator:elbow:loe:t=2:mag=-0.1", "actuator:elbow:abrupt:t=2:mag=1:period=0.5",
         "actuator:elbow:incipient:t=2:mag=1:tau=0", "actuator:elbow:incipient:t=2:mag=1:growth=cubic",
         "actuator:elbow:intermittent:t=2:mag=1:duty=1.5", "actuator:elbow:intermittent:t=2:mag=1:period=0.0001",
         "actuator:elbow:intermittent:t=2:mag=1:end=1", "actuator:elbow:ramp:t=2", "actuator:elbow:abrupt:t=2",
         "actuator:elbow:abrupt:t=20:mag=1", "actuator:nope:abrupt:t=2:mag=1", "actuator:elbow:abrupt:t=2:mag=1:growth=ramp",
         "actuator:elbow:abrupt:t=2:mag=x", "actuator:elbow:abrupt:t=2:mag=1:encoder=primary",
         "actuator:elbow:loe:t=2:mag=1.2:growth=bad", "actuator:elbow:abrupt:t=-1:mag=1",
         "sensor:elbow:primary:offset:t=2:mag=7", "sensor:elbow:primary:offset:t=2", "sensor:elbow:primary:stuck:t=2:mag=1",
         "sensor:elbow:primary:gain:t=2:mag=-2", "sensor:elbow:primary:drift:t=2:mag=11",
         "sensor:elbow:primary:spikes:t=2:mag=0.1:duty=0", "sensor:elbow:third:offset:t=2:mag=0.1",
         "sensor:elbow:primary:dropouts:t=2:tau=1", "sensor:elbow:primary:out_of_range:t=2:mag=101",
         "sensor:elbow:primary:nan:t=2:end=1", "sensor:elbow:primary:dropouts:t=2:period=0", "sensor:elbow:primary:bogus:t=2",
         "sensor:elbow:primary:offset:t=2:mag=0.1:intervals=1", "sensor:elbow:primary:spikes:t=2:mag=0.1:growth=ramp",
         "bogus:elbow:abrupt:t=2", "actuator:elbow:t=2", "actuator:elbow:abrupt:t=2:t=3"]
MODELS = [lambda: ActuatorFault(0, "bogus", 1.0, 1.0), lambda: ActuatorFault(-1, "abrupt", 1.0, 1.0),
          lambda: ActuatorFault(0, "abrupt", 1.0, 1.0, intervals=((1.0, 2.0),)),
          lambda: ActuatorFault(0, "intermittent", 1.0, 1.0, intervals=((1.0, 2.0), (1.5, 3.0))),
          lambda: ActuatorFault(0, "intermittent", 0.5, 1.0, intervals=((1.0, 2.0),)),
          lambda: ActuatorFault(0, "loe", 1.0, 1.2, growth="x"), lambda: ActuatorFault(0, "loe", 1.0, float("nan")),
          lambda: ActuatorFault(0, "incipient", 1.0, 1.0, time_constant=-1), lambda: ActuatorFault(0, "abrupt", 1.0, 1.0, t_end=0.5),
          lambda: SensorFault(0, "primary", "bogus", 1.0), lambda: SensorFault(0, "primary", "offset", 1.0, period=0),
          lambda: SensorFault(0, "side", "offset", 1.0), lambda: SensorFault(0, "primary", "spikes", 1.0, duty=2),
          lambda: SensorFault(0, "primary", "drift", 1.0, t_end=1.0), lambda: SensorFault(True, "primary", "gain", 1.0)]
CAMPAIGN = """title = "c"
robot = "ed7220c"
duration = 2.0
onset = [0.5, 1.0]
[motion]
hold = { weight = 1 }
"""
CLASSES = ["[classes.sensor_stuck]\nmagnitude = [0.1, 0.2]", "[classes.actuator_loe]\nmagnitude = [0.5, 0.99]",
           "[classes.sensor_nan]\nsigned = true", "[classes.actuator_abrupt]\nmagnitude = [0.5, 2.0]",
           "[classes.sensor_spikes]\nmagnitude = [0.1, 0.2]\nduty = [0.5, 1.5]", "[classes.sensor_dropouts]\nperiod = [0, 1]",
           "[classes.bogus]\nweight = 1", "[classes.actuator_abrupt]\nweight = 0", "[classes.actuator_loe]\nsigned = true",
           "[classes.sensor_offset]\nmagnitude = [-0.1, 0.2]", "[classes.actuator_incipient]\nmagnitude = [0.1, 0.2]\ntime_constant = [0.0, 1.0]",
           "[classes.sensor_gain]\nperiod = [0.5, 1.0]\nmagnitude = [0.1, 0.2]", "[classes.actuator_intermittent]\nmagnitude = [0.1]"]


def messages(tmp: Path) -> dict:
    """Each bad input -> 'ErrorType: message' ('accepted' if none); the recording's keys."""
    out = {}
    for s in SPECS:
        try:
            scenario.load("fig10", extra_faults=[s], replace_faults=True)
            out[f"spec {s}"] = "accepted"
        except Exception as e:
            out[f"spec {s}"] = f"{type(e).__name__}: {e}"
    for k, m in enumerate(MODELS):
        try:
            m()
            out[f"model {k}"] = "accepted"
        except Exception as e:
            out[f"model {k}"] = f"{type(e).__name__}: {e}"
    for k, c in enumerate(CLASSES):
        p = tmp / "c.toml"
        p.write_text(CAMPAIGN + c + "\n")
        try:
            spec.load(p)
            out[f"campaign {k}"] = "accepted"
        except Exception as e:
            out[f"campaign {k}"] = f"{type(e).__name__}: {e}".replace(str(tmp), "<tmp>")
    return out


def test_error_messages_are_mains(tmp_path):
    recorded = json.loads(Path(__file__).with_name("fault_errors_main.json").read_text())
    now = messages(tmp_path)
    assert list(now) == list(recorded)
    assert all("accepted" != v and "\n" not in v for v in now.values())
    differ = {k: (recorded[k], now[k]) for k in recorded if now[k] != recorded[k]}
    assert not differ, differ
