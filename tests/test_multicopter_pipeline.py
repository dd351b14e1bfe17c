"""Sentences of the L-frame pipeline section (spinlin.studies.multicopter_pipeline) follow the data (issue #13:
every verdict sentence computed from data.json)."""

import copy

from spinlin.studies.multicopter_pipeline import (lframe_flight_sentence, lframe_lqr_sentence, lframe_pbh_sentence,
                                                  lframe_table, lframe_validation_sentence, yaw_thrust_independent)
from spinlin.model.catalogue import get_vehicle


def _pbh(ctrb, margin=1e-2):
    return {"controllable": ctrb, "stabilizable": ctrb, "margin": margin, "decades": 7.0, "ctrb_rank": 11, "n": 11,
            "offending": []}


def _flight(start, ok, ratio=0.005, lim=0.0):
    return {"start": start, "recovered": ok, "final_ratio": ratio, "fraction_at_limit": lim, "peak_tilt_deg": 20.0,
            "diverged": False, "final_position_error": 0.001, "final_tilt_deg": 0.1, "deviation": [1.0, ratio]}


def _data():
    feas = {"inputs": 2, "feasible": True, "independent": False, "full": _pbh(False), "reduced": _pbh(True, 1e-2),
            "attitude": _pbh(False), "lqr": {"decay": 1.2, "rate_fix": False},
            "saturation": {"log10_p": -58.3, "log10_p_lower": -58.6, "sigma_u_max": 0.1},
            "check": {"speed": 0.0018, "thrust": 0.0018},
            "sim": {"t": [0, 5], "dt": 0.005, "duration": 5.0, "flights": [_flight("tilt", True), _flight("offset", True)]}}
    infeas = {"inputs": 1, "feasible": False, "independent": False, "full": _pbh(False), "reduced": _pbh(True, 4e-3),
              "attitude": _pbh(True)}
    return {"order": ["bispinner", "quadrotor-fail234"], "tilt_deg": 20.0, "offset_m": 0.5, "check_deg": 0.05,
            "check_T": 0.5, "recover_position": 0.01, "recover_tilt_deg": 0.5, "tol": 1e-9,
            "vehicles": {"bispinner": feas, "quadrotor-fail234": infeas}}


def test_pbh_sentence_follows_the_data():
    d = _data()
    s = lframe_pbh_sentence(d)
    assert "controllable for 2 of 2 vehicles" in s and "smallest margin 0.004, quadrotor-fail234" in s
    assert "for 2 of 2 vehicles, the criterion" in s and "(27) has an uncontrollable" in s
    d2 = copy.deepcopy(d)
    d2["vehicles"]["bispinner"]["reduced"]["controllable"] = False
    d2["vehicles"]["bispinner"]["full"]["controllable"] = True  # now disagrees with the criterion
    s2 = lframe_pbh_sentence(d2)
    assert "controllable for 1 of 2 vehicles" in s2 and "for 1 of 2 vehicles, the criterion" in s2


def test_lqr_and_flight_sentences_follow_the_data():
    d = _data()
    s = lframe_lqr_sentence(d)
    assert "1 of 1 vehicles" in s and "not designed: quadrotor-fail234" in s and "10^-58.3" in s
    assert "needs the stated" not in s
    d["vehicles"]["bispinner"]["lqr"]["rate_fix"] = True
    assert "bispinner needs the stated 1e-06 weight" in lframe_lqr_sentence(d)
    f = lframe_flight_sentence(d)
    assert "2 of 2 flights" in f and "no thrust reaches a limit" in f
    d["vehicles"]["bispinner"]["sim"]["flights"][1] = _flight("offset", False, ratio=0.3, lim=0.25)
    f2 = lframe_flight_sentence(d)
    assert "1 of 2 flights" in f2 and "not: bispinner (offset)" in f2 and "25 % (bispinner, offset)" in f2
    v = lframe_validation_sentence(d)
    assert "0.18 %" in v
    head, rows = lframe_table(d)
    assert len(rows) == 2 and all(len(r) == len(head) for r in rows) and rows[1][6] == "infeasible hover"


def test_yaw_thrust_criterion_on_the_catalogue():
    """Independent of the model: mixed spin senses among >= 2 working propellers give rank 2."""
    assert yaw_thrust_independent(get_vehicle("quadrotor-fail4"))
    assert yaw_thrust_independent(get_vehicle("quadrotor-fail34"))  # props 1 and 2 turn opposite ways
    assert not yaw_thrust_independent(get_vehicle("quadrotor-fail24"))  # props 1 and 3 turn the same way
    assert not yaw_thrust_independent(get_vehicle("bispinner"))


def test_lqg_sentence_follows_the_data():
    from spinlin.studies.multicopter_pipeline import lqg_sentence
    case = {"vehicle": "quadspinner", "sigma_actuator": 0.33, "predicted_union": 3.8e-3, "predicted_lower": 9.6e-4,
            "observed": 2.9e-3, "se": 1.5e-4, "interval": [2.6e-3, 3.2e-3], "diverged": 0,
            "limit_z": {"f_min1": -2.0}, "limit_z_shifted": {"f_min1": -0.3}, "limit_pred": {"f_min1": [9.6e-4, 7.7e-4]},
            "limit_obs": {"f_min1": [7.7e-4, 1e-4]}, "offset_predicted": [0.0215], "offset_observed": [0.0221],
            "thrust_deficit": [0.022], "max_final_position_error": 0.05}
    d = {"n_flights": 30, "duration": 3.0, "dt": 1e-3, "seed": 1, "cases": [case]}
    s = lqg_sentence(d)
    assert "in 1 of 1 cases" in s and "(outside)" not in s and "0.80–0.80 × the (54) tail" in s
    assert "largest relative difference 3 %" in s
    case["interval"] = [4.0e-3, 4.4e-3]  # above the union bound
    s2 = lqg_sentence(d)
    assert "in 0 of 1 cases" in s2 and "(outside)" in s2


def test_delay_sentence_follows_the_data():
    from spinlin.studies.multicopter_failsafe import delay_sentence

    def fl(d, ok, z):
        return {"delay": d, "recovered": ok, "diverged": False, "t_recover": 3.0, "min_z": z, "time_at_f_max": 0.5,
                "max_position_error": -z, "final_position_error": 0.05 if ok else 30.0}
    data = {"failed": [4], "dt": 0.005, "duration": 10.0, "t_fail": 1.0, "band": 0.02, "target_spin": 19.86,
            "flights": [fl(0.0, True, -0.88), fl(0.2, True, -4.7), fl(0.4, False, -240.0)]}
    s = delay_sentence(data)
    assert "2 of 3 flights recover" in s and "longest delay recovered is 200 ms" in s
    assert "not recovered within 9 s of the loss from 400 ms on" in s and "lowest z -240 m" in s
    assert "grows from 0.88 m to 4.70 m" in s
    data["flights"][2]["recovered"] = True
    s2 = delay_sentence(data)
    assert "3 of 3" in s2 and "not recovered" not in s2 and "longest delay recovered is 400 ms" in s2
