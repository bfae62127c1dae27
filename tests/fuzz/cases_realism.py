"""Fuzz cases of issue 17: [actuator] limits, the sampled-data [controller], path references.

Split from :mod:`tests.fuzz.cases` (which calls :func:`realism_cases` with its base
document, its simulate command line and its TOML writer).
"""

from __future__ import annotations

import copy

from .harness import Case

_NAN, _INF = float("nan"), float("inf")


def realism_cases(base, *, argv, dumps) -> list[Case]:
    """[actuator] limits, the sampled-data [controller] options, reference.hold_last (issue 17).

    Each refused value: exit 2, one line; each valid combination: exit 0.
    """
    bad_pair = {"short": [12.0], "long": [12.0] * 3, "zero": [12.0, 0.0], "neg": [-12.0, 12.0],
                "nan": [_NAN, 12.0], "inf": [_INF, 12.0], "string": "12,12",
                "bool": [True, True], "table": {"x": 12.0}}
    refused: dict[str, dict] = {}
    for name in ("u_max", "i_max"):
        refused.update({f"actuator.{name}-{k}": {"actuator": {name: v}}
                        for k, v in bad_pair.items()})
    refused.update({
        "actuator.unknown": {"actuator": {"v_max": [1.0, 1.0]}},
        "actuator.freeze-without-u_max": {"actuator": {"freeze_adaptation": True}},
        "actuator.freeze-string": {"actuator": {"u_max": [12.0, 12.0],
                                                "freeze_adaptation": "yes"}},
        "actuator.not-a-table": {"actuator": [12.0, 12.0]},
    })
    for label, value in {"zero": 0.0, "neg": -0.01, "nan": _NAN, "inf": _INF, "string": "0.01",
                         "bool": True, "not-a-multiple": 0.0015, "below-dt": 0.0005,
                         "above-duration": 1.0}.items():
        refused[f"controller.sample_time-{label}"] = {"controller": {"sample_time": value}}
    for name, values in {"encoder_counts": {"zero": 0, "neg": -5, "float": 2048.0,
                                            "bool": True, "huge": 2 ** 40},
                         "current_resolution": {"zero": 0.0, "neg": -0.01, "nan": _NAN},
                         "velocity_noise": {"neg": -0.1, "inf": _INF, "string": "0.1"},
                         "current_noise": {"neg": -0.1, "nan": _NAN},
                         "delay": {"string": "true", "int": 1}}.items():
        for label, value in values.items():
            refused[f"controller.{name}-{label}"] = {"controller": {"sample_time": 0.002,
                                                                    name: value}}
        refused[f"controller.{name}-without-sample_time"] = {"controller": {
            name: {"encoder_counts": 2048, "current_resolution": 0.01, "velocity_noise": 0.1,
                   "current_noise": 0.1, "delay": True}[name]}}
    refused["controller.sample_time-backstepping"] = {"controller": {"sample_time": 0.002,
                                                                     "kind": "backstepping"}}
    refused["reference.hold_last-string"] = {"reference": {"hold_last": "yes"}}
    short = [{**base["reference"]["segments"][0], "t_end": 0.02}]   # ends before the 0.05 s run
    refused["reference.shorter-than-duration"] = {"reference": {"segments": short}}
    valid = {
        "actuator-limits": {"actuator": {"u_max": [12.0, 24.0], "i_max": [2.0, 2.0],
                                         "freeze_adaptation": True}},
        "sampled-controller": {"controller": {"sample_time": 0.002, "encoder_counts": 2048,
                                              "current_resolution": 0.01,
                                              "velocity_noise": 0.01, "current_noise": 0.01,
                                              "delay": True}},
        "hold-last-beyond-the-schedule": {"reference": {"segments": short, "hold_last": True}},
    }
    path_refused = {
        "waypoints-one-point": {"kind": "waypoints", "points": [[0.0, 0.0]], "speed": 0.4},
        "waypoints-repeated": {"kind": "waypoints", "points": [[0.0, 0.0], [0.0, 0.0],
                                                            [1.0, 1.0]], "speed": 0.4},
        "waypoints-times-backwards": {"kind": "waypoints", "points": [[0, 0], [1, 0], [2, 1]],
                                      "times": [0.0, 5.0, 4.0]},
        "waypoints-times-short": {"kind": "waypoints", "points": [[0, 0], [1, 0], [2, 1]],
                                  "times": [0.0, 5.0]},
        "waypoints-speed-zero": {"kind": "waypoints", "points": [[0, 0], [1, 0]], "speed": 0.0},
        "waypoints-speed-and-times": {"kind": "waypoints", "points": [[0, 0], [1, 0]],
                                      "speed": 0.4, "times": [0.0, 2.5]},
        "waypoints-points-strings": {"kind": "waypoints", "points": ["0,0", "1,0"],
                                     "speed": 0.4},
        "lemniscate-period-zero": {"kind": "lemniscate", "a": 2.0, "period": 0.0},
        "lemniscate-a-nan": {"kind": "lemniscate", "a": _NAN, "period": 40.0},
        "circle-radius-negative": {"kind": "circle", "radius": -1.0, "speed": 0.3},
        "line-speed-string": {"kind": "line", "start": [0.0, 0.0], "heading": 0.0,
                              "speed": "fast"},
        "kind-unknown": {"kind": "spiral", "a": 1.0},
        "kind-code": {"kind": "__import__('os').system('true')"},
        "csv-missing-file": {"kind": "csv", "file": "no-such-recording.csv"},
        "csv-inline-no-y": {"kind": "csv", "t": [0.0, 1.0, 2.0], "x": [0.0, 1.0, 2.0]},
        "csv-inline-t-backwards": {"kind": "csv", "t": [0.0, 2.0, 1.0], "x": [0.0, 1.0, 2.0],
                                   "y": [0.0, 0.0, 0.0]},
        "circle-turns-too-fast": {"kind": "circle", "radius": 0.1, "speed": 0.5},  # |ω| 5 > 1
        "segments-key-on-a-path": {"kind": "lemniscate", "a": 2.0, "period": 40.0,
                                   "segments": []},
    }
    path_valid = {
        "lemniscate": {"kind": "lemniscate", "a": 2.0, "period": 40.0, "center": [2.0, 2.0]},
        "circle": {"kind": "circle", "radius": 1.5, "speed": 0.3, "center": [2.0, 3.5]},
        "line": {"kind": "line", "start": [0.0, 0.0], "heading": 0.5, "speed": 0.4},
        "waypoints": {"kind": "waypoints", "points": [[0, 0], [2, 1], [4, 0]], "speed": 0.4},
        "csv-inline": {"kind": "csv", "t": [0.1 * k for k in range(41)],
                       "x": [2.0 + 0.04 * k for k in range(41)],
                       "y": [2.0 + 0.01 * k * k / 40 for k in range(41)], "knot_spacing": 1.0},
    }
    cases = []
    for group, expect in ((path_refused, 2), (path_valid, 0)):
        for label, ref in group.items():
            doc = copy.deepcopy(base)
            doc["reference"] = ref
            del doc["initial"]["reference"]          # a path sets the reference pose itself
            cases.append(Case(f"{'refuse' if expect == 2 else 'valid'}-reference.{label}",
                              argv, dumps(doc), expect=(expect,)))
    doc = copy.deepcopy(base)
    doc["reference"] = path_valid["lemniscate"]      # initial.reference [2, 2, 0] is off it
    cases.append(Case("refuse-reference.initial-pose-off-the-path", argv, dumps(doc),
                      expect=(2,)))
    for group, expect in ((refused, 2), (valid, 0)):
        for label, changes in group.items():
            doc = copy.deepcopy(base)
            for table, fields_ in changes.items():
                if isinstance(fields_, dict) and isinstance(doc.get(table), dict):
                    doc[table].update(fields_)
                else:
                    doc[table] = fields_
            cases.append(Case(f"{'refuse' if expect == 2 else 'valid'}-{label}", argv,
                              dumps(doc), expect=(expect,)))
    return cases
