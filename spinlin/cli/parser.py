"""Argument parser of the ``spinlin`` command (:func:`build_parser`, :func:`parse_args`)."""

from __future__ import annotations

import argparse
import math
from typing import Any, Sequence

from .._version import __version__
from ..analysis.frames import INITIAL_KEYS
from ..analysis.saturation import NoiseModel
from ..model.catalogue import CATALOGUE
from ..model.multicopter_catalogue import MULTICOPTER_CATALOGUE
from ..model.vehicle import GYRO_MODES, THRUST_SPEEDS
from ..sim.controllers.factory import CONTROLLERS
from .common import PROG
from .saturation import NOISE_OPTIONS

__all__ = ["build_parser", "parse_args", "DefaultValue", "DEFAULT_DURATION"]


class DefaultValue(float):
    """A float option default that can be told from the same number typed on the command line."""


#: Default of ``simulate --duration`` [s] (with ``--reference-yaml``: the file's whole run).
DEFAULT_DURATION = DefaultValue(3.0)

_NOISE = NoiseModel()  # SPEC §5 defaults, for the help texts
_NOISE_WORDS = (f"position {_NOISE.sigma_position * 1e3:g} mm, attitude {math.degrees(_NOISE.sigma_attitude):g} deg, "
                f"rates {_NOISE.sigma_rates:g} rad/s, motor {_NOISE.sigma_motor:g} N, "
                f"actuator {_NOISE.sigma_actuator:g} N")

_SIMULATE_DESCRIPTION = """\
Closed-loop simulation of VEHICLE from (a perturbation of) its relaxed hover, or (--reference-yaml FILE)
a run of the public Bernardes2023 reference simulator's parameter file FILE.

Plant: RK4 at --dt (default 1e-3 s) with the vehicle's gyro mode; controllers at 1 kHz act on
measurements (ideal unless --noise).  Prints status, final tilt of the spin axis, maximum
position error, saturation frequency (tables, or one JSON object with --json).  The MNV
controller acts on attitude only (no position feedback), so its position error is not bounded."""

_SIMULATE_EPILOG = "--initial keys (KEY=VALUE ..., after VEHICLE; applied to the relaxed hover in this order:\n" \
    "C/L deviations, tilt, absolute rates):\n" + "\n".join(
        f"  {k:<11s} {'[' + u + ']':<8s} {m}" for k, (u, m) in INITIAL_KEYS.items() if m) + """

examples:
  spinlin simulate monospinner --controller lqr --initial roll_deg=10 pitch_deg=-5 --duration 5
  spinlin simulate bernardes2023 --controller mnv --kappa 0 --initial tilt_deg=45 rate_scale=0.3 --json
  spinlin simulate bernardes2023 --controller mnv --reference-code --duration 4 \\
      --initial tilt_deg=45 omega_z=5.30405206 --out ref.npz      (SPEC §7: the reference CSV)
  spinlin simulate --reference-yaml default.yaml [--no-noise] [--seed N] [--duration S]
      (the reference simulator's own parameter file: vehicle, MNV gains, initial state, goals, noise)"""


def _common_flags(parser: argparse.ArgumentParser, default: Any) -> None:
    """Add ``--json`` and ``--debug`` with ``default`` (``SUPPRESS`` on subparsers)."""
    parser.add_argument("--json", action="store_true", default=default,
                        help="print exactly one JSON object on stdout instead of tables")
    parser.add_argument("--debug", action="store_true", default=default,
                        help="re-raise errors with a traceback instead of a one-line message")


def _vehicle_args(parser: argparse.ArgumentParser, optional: bool = False) -> None:
    parser.add_argument("vehicle", metavar="VEHICLE", **({"nargs": "?", "default": None} if optional else {}),
                        help=f"catalogue name ({', '.join(CATALOGUE)}; multicopters: {', '.join(MULTICOPTER_CATALOGUE)}) "
                             "or path of a vehicle TOML file"
                             + (" (not with --reference-yaml)" if optional else ""))
    parser.add_argument("--gyro", choices=GYRO_MODES, default=None,
                        help="override the vehicle's rotor gyroscopic coupling (SPEC §2)")
    parser.add_argument("--thrust-speed", choices=THRUST_SPEEDS, default=None,
                        help="override the rotor speed used in f_P = k_f Omega^2 (SPEC §2)")


def _add_analysis_parsers(sub) -> None:
    """``vehicles``, ``hover``, ``linearize``, ``controllability``, ``lqr``."""
    p = sub.add_parser("vehicles", help="table of the catalogue vehicles (or one as a TOML file)",
                       description="List the catalogue vehicles with mass and hover thrust; with --toml NAME "
                                   "print one vehicle as a TOML file to edit and pass back as VEHICLE.")
    p.add_argument("--toml", default=None, metavar="NAME",
                   help="print vehicle NAME (catalogue name or TOML path) as TOML, e.g. "
                        "'spinlin vehicles --toml monospinner > my.toml; spinlin hover my.toml'")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("hover", help="relaxed-hover equilibrium (Zhang2019 (9)-(12), (24)-(27))",
                       description="Solve the relaxed hover of a vehicle.")
    _vehicle_args(p)
    p.add_argument("--all", action="store_true", help="search for and list every distinct physical solution")
    p.add_argument("--rule", default=None, metavar="RULE",
                   help="multicopters: selection within the N-1 hover family (SPEC-multicopter §3.4): min-power "
                        "(default), max-margin, symmetric, conventional, or ratio:A/B=V (speed of propeller A over "
                        "B, numbered from 1)")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("linearize", help="A, B about the hover in the C/L frames (Zhang2019 (33)-(34))",
                       description="Linearise about the relaxed hover (12 states; 11 with --reduced).")
    _vehicle_args(p)
    p.add_argument("--reduced", action="store_true", help="remove the yaw state psi (Zhang2019 (36))")
    p.add_argument("--attitude", action="store_true",
                   help="multicopters: the reduced-attitude model (27) of Mueller2016 (5 states, N-1 thrust inputs) "
                        "about the min-power hover (default for multicopters: the L-frame model, one thrust input "
                        "per working propeller)")
    p.add_argument("--motor", action="store_true",
                   help="append the motor-force state (Zhang2019 (42)-(43)); needs tau_mot > 0")
    p.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="zero-order-hold discretisation with sample time DT [s]")
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("controllability", help="PBH test of the full and reduced systems (Zhang2019 Sec. 3.2)",
                       description="PBH controllability / stabilisability of the 12-state and reduced "
                                   "11-state systems, with the reduced tests (37)-(39) for fixed-axis vehicles.")
    _vehicle_args(p)
    _common_flags(p, argparse.SUPPRESS)

    p = sub.add_parser("lqr", help="LQR gain with Zhang2019 Sec. 4 costs (multicopters: on (27), Mueller2016 Sec. 4 weights)",
                       description="LQR on the reduced (motor-augmented when tau_mot > 0) model.")
    _vehicle_args(p)
    p.add_argument("--lframe", action="store_true",
                   help="multicopters: design on the reduced motor-augmented L-frame model with Zhang2019's weights "
                        "(one thrust input per working propeller) instead of (27)")
    p.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="discrete design after ZOH at sample time DT [s] (Zhang2019 (46): 0.001)")
    _common_flags(p, argparse.SUPPRESS)


def _add_simulate_parser(sub) -> None:
    p = sub.add_parser("simulate", help="closed-loop simulation (LQR or MNV controller)",
                       description=_SIMULATE_DESCRIPTION, epilog=_SIMULATE_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _vehicle_args(p, optional=True)
    p.add_argument("--controller", default=None, choices=CONTROLLERS + ("cascade",),
                   help="lqr: continuous LQR on the reduced model (Zhang2019 Sec. 4) at 1 kHz; "
                        "lqr-discrete: ZOH design at 1 kHz with steady-state Kalman filter (Zhang2019 (46)-(50)); "
                        "lqr-attitude: LQR on roll/pitch/rates only (no position feedback); "
                        "mnv: middle-normal-vector controller (Bernardes2023 Sec. 6; swashplateless only). "
                        "Multicopters: lqr (L-frame model, exact state), lqr-discrete (1 kHz LQR + Kalman; noise "
                        "with --noise) or cascade (Mueller2016's position loop and LQR on (27)); --initial keys "
                        "roll_deg, pitch_deg, yaw_deg, s_*, v_*, p, q, r. Required unless --reference-yaml")
    p.add_argument("--kappa", type=int, default=None, metavar="K",
                   help="MNV controller order of BernardesThesis (8.30) (default 1, Bernardes2023 Table 2)")
    p.add_argument("--reference-code", action="store_true",
                   help="MNV only: reproduce the public reference simulator (SPEC §7): MNV as coded, gyro term "
                        "'reference-code' (unless --gyro is given), mirrored gravity, explicit Euler on the body "
                        "velocity, controller every plant step, swashplate direction one step late. "
                        "Cross-validation only, not physics")
    p.add_argument("--reference-yaml", default=None, metavar="FILE",
                   help="fly a parameter file of the public reference simulator (its default.yaml, sim1.yaml, "
                        "sim2.yaml keys: vehicle, MNV as coded, initial state, goal schedule, noise; SPEC §7); "
                        "its noise is drawn seeded from --seed with the simulator's distributions. Not with "
                        "VEHICLE, --controller, --kappa, --reference-code, --dt, --initial, --noise, --gyro, "
                        "--thrust-speed")
    p.add_argument("--no-noise", action="store_true",
                   help="with --reference-yaml: turn the file's random noise off (the spin-angle drift stays)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION, metavar="S",
                   help="simulated time [s] (default 3; with --reference-yaml the file's run, and S only "
                        "shortens it)")
    p.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="plant step [s] (default 1e-3, RK4; with --reference-code 1e-4, Euler); the controller "
                        "period (1e-3 s) must be a multiple of it")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the noise generator (default 0)")
    p.add_argument("--initial", nargs="+", default=[], metavar="KEY=VALUE",
                   help="initial-state changes relative to the relaxed hover (keys below)")
    p.add_argument("--noise", action="store_true",
                   help=f"sensor and actuator noise with the SPEC §5 defaults ({_NOISE_WORDS})")
    p.add_argument("--out", default=None, metavar="PATH.npz",
                   help="write SimResult.as_arrays() (t, x, y, cmd, applied, status, ...) with numpy.savez")
    p.add_argument("--figure", default=None, metavar="PATH.png",
                   help="write a figure: m(t) (swashplateless) or roll/pitch deviation (fixed-axis), body rates, "
                        "commands")
    _common_flags(p, argparse.SUPPRESS)


def _add_saturation_parser(sub) -> None:
    p = sub.add_parser("saturation", help="per-step input-saturation probability (Zhang2019 (46)-(54), SPEC §5)",
                       description="Discrete LQR + steady-state Kalman filter at DT, Lyapunov covariance of "
                                   "the true input and the Gaussian probability per time step of leaving each "
                                   "actuator limit (log10; never underflows).")
    _vehicle_args(p)
    for dest, field_name, unit, scale in NOISE_OPTIONS:
        what = "roll/pitch measurement" if dest == "sigma_attitude" else dest[6:].replace("_", " ")
        p.add_argument("--" + dest.replace("_", "-"), dest=dest, type=float, default=None, metavar="S",
                       help=f"{what} noise sigma [{unit}] (default {getattr(_NOISE, field_name) / scale:g}, SPEC §5)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="DT",
                   help="controller / filter sample time [s] (default 0.001, Zhang2019 (46))")
    _common_flags(p, argparse.SUPPRESS)


def _add_sweep_parser(sub) -> None:
    from ..studies.sweep_studies import STUDIES

    p = sub.add_parser("sweep", help="grid / Monte Carlo sweep (resumable; local processes or dask)",
                       description="Evaluate a study at every point of a parameter grid. One record per point "
                                   "is written atomically under --out; --resume continues a killed sweep; the "
                                   "table OUT/results.json is identical whatever the executor and worker count "
                                   "(point i draws from SeedSequence(seed, spawn_key=(i,))).")
    p.add_argument("--study", required=True, choices=sorted(STUDIES),
                   help="saturation: saturation probability of each design; montecarlo: the same (or hover) "
                        "for a vehicle with randomly perturbed mass and inertia")
    p.add_argument("--vehicle", required=True, metavar="VEHICLE",
                   help=f"catalogue name ({', '.join(CATALOGUE)}) or path of a vehicle TOML file")
    p.add_argument("--param", action="append", default=[], metavar="NAME=SPEC",
                   help="grid axis: NAME=start:stop:num (linspace), NAME=v1,v2,... or NAME=value; repeatable "
                        "(last varies fastest). Names: noise sigmas (SI, attitude in rad), dt, scalar vehicle "
                        "fields, r_P_x, inertia_xy, ...; montecarlo also rel_sigma_mass, rel_sigma_inertia, "
                        "sigma_tilt, analysis")
    p.add_argument("--repeat", type=int, default=1, metavar="R",
                   help="evaluate every grid point R times, each with its own seed (Monte Carlo; default 1)")
    p.add_argument("--seed", type=int, required=True, metavar="N", help="sweep seed (>= 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (manifest, points/, results.json)")
    p.add_argument("--name", default=None, help="sweep name (default STUDY-VEHICLE)")
    p.add_argument("--resume", action="store_true", help="continue the sweep already in DIR (its seed, grid, study and vehicle must match; a changed input is refused, naming it)")
    p.add_argument("--retry-failed", action="store_true", help="with --resume: evaluate failed points again")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="local worker processes (default: one per CPU; 1 = in this process)")
    p.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                   help="run on a dask.distributed cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _common_flags(p, argparse.SUPPRESS)


def _add_benchmark_parser(sub) -> None:
    """Parser of ``benchmark`` (LQR vs MNV, issue #5)."""
    from ..studies.scenarios import SCENARIOS, SIZES

    p = sub.add_parser("benchmark", help="LQR vs MNV closed-loop benchmark (seeded Monte Carlo scenarios)",
                       description="Run benchmark scenarios (spinlin.studies.scenarios) on the complete and reference-code "
                                   "bernardes2023 plants (and the monospinner with its LQR) and print the summary "
                                   "rows, every number with its 95 % interval. The full report with figures is "
                                   "analyses/benchmark_lqr_vs_mnv.py.")
    p.add_argument("--scenario", action="append", choices=list(SCENARIOS), default=None,
                   help="scenario to run (repeatable; default: recovery)")
    p.add_argument("--size", choices=list(SIZES), default="smoke",
                   help="Monte Carlo size (default smoke: seconds; quick: the report's size)")
    p.add_argument("--plant", action="append", choices=["complete", "reference", "monospinner"], default=None,
                   help="plant (repeatable; default: complete and reference)")
    p.add_argument("--seed", type=int, default=2026, metavar="N", help="master seed (default 2026)")
    _common_flags(p, argparse.SUPPRESS)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of the ``spinlin`` command.

    Returns
    -------
    argparse.ArgumentParser
        Parser with the subcommands ``vehicles``, ``hover``, ``linearize``, ``controllability``,
        ``lqr``, ``simulate``, ``saturation``, ``sweep`` and ``benchmark`` (stored in ``args.command``).
    """
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Relaxed hover, L-frame linearisation, PBH controllability and LQR "
                    "for spinning single-rotor aircraft.",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    _common_flags(parser, False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_analysis_parsers(sub)
    _add_simulate_parser(sub)
    _add_saturation_parser(sub)
    _add_sweep_parser(sub)
    _add_benchmark_parser(sub)
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse command-line arguments.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    argparse.Namespace
        With ``command``, ``json``, ``debug`` and the subcommand's options.

    Raises
    ------
    SystemExit
        On usage errors (status 2, argparse's message on stderr) and ``--help``.
    """
    return build_parser().parse_args(None if argv is None else list(argv))
