"""``spinlin saturation``: per-step input-saturation probability (Zhang2019 (46)-(54), SPEC §5)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..analysis.hover import solve_hover
from ..report.text import text_table
from .common import OptionError, as_options, check_dt, load_vehicle, num

__all__ = ["NOISE_OPTIONS", "noise_from_args", "run_saturation"]

#: ``--sigma-*`` options: (option dest, NoiseModel field, unit, factor to SI).
NOISE_OPTIONS = (
    ("sigma_position", "sigma_position", "m", 1.0),
    ("sigma_attitude", "sigma_attitude", "deg", math.pi / 180.0),
    ("sigma_rates", "sigma_rates", "rad/s", 1.0),
    ("sigma_motor", "sigma_motor", "N", 1.0),
    ("sigma_actuator", "sigma_actuator", "N", 1.0),
)
_LIMIT_BOUNDS = {  # log_p_parts key -> (limits key, unit)
    "f_min": ("f_min", "N"), "f_max": ("f_max", "N"),
    "rotor_low": ("thrust_low", "N"), "rotor_high": ("thrust_high", "N"), "alpha_max": ("alpha_max", "rad"),
}


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


#: Library parameter -> option (with the option's unit where it differs from SI), for :func:`as_options`.
_OPTIONS = {"dt": "--dt", "noise": "--sigma-*",
            **{f: (_option(d), s, u) if s != 1.0 else _option(d) for d, f, u, s in NOISE_OPTIONS}}


def noise_from_args(args: argparse.Namespace):
    """:class:`~spinlin.analysis.saturation.NoiseModel` of the ``--sigma-*`` options (SPEC §5 defaults)."""
    from ..analysis.saturation import NoiseModel

    given = {}
    for dest, field_name, _, scale in NOISE_OPTIONS:
        value = getattr(args, dest)
        if value is not None:
            if not (math.isfinite(value) and value > 0):
                raise OptionError(_option(dest), value, "must be a finite number > 0")
            given[field_name] = value * scale
    return NoiseModel(**given)


def _limit_rows(res) -> list[list[str]]:
    if "propellers" in res.limits:  # a multicopter: per-propeller thrust limits and their union bound
        lim = res.limits
        rows = []
        for j, k in enumerate(lim["propellers"]):
            rows.append([f"f_min{k}", f"{num(lim['f_min'][j])} N", num(res.log_p_parts[f"f_min{k}"] * math.log10(math.e))])
            rows.append([f"f_max{k}", f"{num(lim['f_max'][j])} N", num(res.log_p_parts[f"f_max{k}"] * math.log10(math.e))])
        rows.append(["largest single limit (lower bound)", "", num(res.log_p_parts["max"] * math.log10(math.e))])
        rows.append(["total (union upper bound)", "", num(res.log10_p)])
        return rows
    rows = []
    for key, lp in res.log_p_parts.items():
        lim_key, unit = _LIMIT_BOUNDS.get(key, (key, "-"))
        bound = res.limits.get(lim_key)
        if bound is None:
            text = "none"
        elif unit == "rad":
            text = f"{num(math.degrees(bound))} deg"
        else:
            text = f"{num(bound)} {unit}"
        rows.append([key, text, num(float(lp) * math.log10(math.e))])
    rows.append(["total", "", num(res.log10_p)])
    return rows


def run_saturation(args: argparse.Namespace) -> tuple[dict, str]:
    """Discrete LQR + Kalman covariance analysis and the per-step probability of each limit."""
    from ..analysis.lqr import design_model
    from ..analysis.saturation import saturation_analysis

    dt = check_dt(args.dt)
    noise = noise_from_args(args)
    v = load_vehicle(args, multicopter=True)
    h = solve_hover(v)
    inputs = list(design_model(v, h).inputs)
    with as_options(_OPTIONS):  # dt and sigma ranges (noise_bounds), named as the options
        res = saturation_analysis(v, noise, dt, hover=h)
    out: dict[str, Any] = {"vehicle": v.name, "kind": v.kind, "inputs": inputs}
    out.update(res.as_dict())
    n = noise
    lines = [
        f"input-saturation probability of {v.name} ({v.kind}) per time step, dt = {num(dt)} s "
        f"(Zhang2019 (46)-(54))",
        f"  noise sigma: position {num(n.sigma_position)} m, roll/pitch {num(math.degrees(n.sigma_attitude))} deg, "
        f"rates {num(n.sigma_rates)} rad/s, motor {num(n.sigma_motor)} N, actuator {num(n.sigma_actuator)} N",
        f"  mean thrust f_bar = {num(res.thrust)} N; extended closed-loop spectral radius "
        f"{num(res.closed_loop_spectral_radius, 8)}",
        "input standard deviation (54b):",
        text_table(["input", "sigma_u [N]"], [[name, num(s)] for name, s in zip(inputs, res.sigma_u)], indent="  "),
        "probability per step of exceeding each limit:",
        text_table(["limit", "bound", "log10 P [-]"], _limit_rows(res), indent="  "),
    ]
    return out, "\n".join(lines)
