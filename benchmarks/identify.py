#!/usr/bin/env python3
"""Identification round trips: every acceptance figure of the identification, and its wall time.

For each noise level (default 0.005 and 0.035 rad), logs are made from the
committed FMU with a parameter set perturbed from nominal (stiffness x1.3,
alpha 0.55, A x1.3, beta x0.7, gamma x1.35, D x1.3), open-loop excitation
(``identification_excitation``: nested cycles then a multisine, 60 s,
sampled at 40 Hz, Gaussian angle noise); estimation and validation use
different multisine phases and noise seeds. Then ``identify`` (the library
behind ``identify.py``; with ``--fix n=3`` unless ``--free-n``) and:

- ``validation_rmse_over_noise``: validation RMSE / noise (goal <= 1.2);
- ``elastic_moment_error``: RMS of ``alpha K(q) q`` over the excited angle range, relative to
  the truth's range (goal 0.05 at 0.005 rad, 0.10 at 0.035 rad);
- ``hysteretic_moment_error``: RMS of ``(1-alpha) K(q) z`` along the validation data, relative
  to its range (goal 0.10 at 0.005 rad);
- ``max_sigma_distance``: largest |estimate - truth mapped into the normalisation| / stderr
  (goal <= 3);
- ``controller_rmse_ratio``: RMSE of the observer-based controller designed on the identified
  model against the true plant, over the RMSE with the true model (goal <= 1.10);
- ``wall_time_s``: of the identification of one 60 s, 40 Hz log (goal < 120 s on 2 cores);
- the nominal model's validation RMSE and moment errors, for scale.

``--json`` prints one object.
"""

import argparse
import json
import sys
import time


def round_trip(noise: float, fix_n: bool = True, seed: int = 0, amplitude: float = None,
               duration: float = 60.0, tracking: bool = False) -> dict:
    import numpy as np

    from softarm.identification.cli import DEFAULT_FREE, identify
    from softarm.identification.evaluate import (controller_rmse, elastic_moment_error,
                                                 hysteretic_moment_error, sigma_distances, values_of)
    from softarm.identification.normalisation import DEFAULT_NORMALISATION
    from softarm.identification.synthetic import excitation_log, fmu_overrides, tracking_log
    from softarm.model import nominal_parameters

    nominal = nominal_parameters()
    truth = nominal.with_overrides(k=tuple(1.3 * c for c in nominal.k), alpha=0.55, A=0.15 * 1.3,
                                   beta=0.98 * 0.7, gamma=0.25 * 1.35, D=nominal.D * 1.3)
    logs = [excitation_log(truth, nominal, duration, noise, phases=phases, seed=100 * seed + k + 1,
                           name=f"synthetic-{k}", **({} if amplitude is None else {"amplitude": amplitude}))
            for k, phases in enumerate((seed, seed + 7))]
    estimation = [logs[0]]
    if tracking:
        # Closed loop: the controller on the nominal model tracking the sine (the task's region).
        estimation.append(tracking_log(truth, nominal, duration, noise, seed=100 * seed + 3))
    fixed = {"A": DEFAULT_NORMALISATION.value}
    free = [n for n in DEFAULT_FREE if not (fix_n and n == "n")]
    if fix_n:
        fixed["n"] = truth.n
    t0 = time.perf_counter()
    outcome = identify(estimation, [logs[1]], nominal, free, fixed, DEFAULT_NORMALISATION)
    wall = time.perf_counter() - t0
    result = outcome["result"]
    tv, nv = values_of(truth), values_of(nominal)
    q_range = (float(np.min(logs[0].meas_q)), float(np.max(logs[0].meas_q)))
    geometry = {"L": truth.L, "m": truth.m, "g": truth.g}
    sigma = sigma_distances(result, tv, DEFAULT_NORMALISATION)
    rmse_true_model = controller_rmse(truth, fmu_overrides(truth))
    rmse_identified = controller_rmse(outcome["params"], fmu_overrides(truth))
    return {
        "noise_rad": noise, "n_fixed": fix_n, "log_duration_s": duration, "tracking_log": tracking,
        "validation_rmse_rad": outcome["validation_rmse_rad"],
        "validation_rmse_over_noise": outcome["validation_rmse_rad"] / noise,
        "nominal_validation_rmse_rad": outcome["nominal_validation_rmse_rad"],
        "fit_rmse_rad": result.rmse,
        "elastic_moment_error": elastic_moment_error(result.values, tv, q_range),
        "hysteretic_moment_error": hysteretic_moment_error(result.values, tv, logs[1], geometry),
        "nominal_elastic_moment_error": elastic_moment_error(nv, tv, q_range),
        "nominal_hysteretic_moment_error": hysteretic_moment_error(nv, tv, logs[1], geometry),
        "sigma_distances": sigma, "max_sigma_distance": max(abs(v) for v in sigma.values()),
        "controller_rmse_true_model_rad": rmse_true_model,
        "controller_rmse_identified_rad": rmse_identified,
        "controller_rmse_ratio": rmse_identified / rmse_true_model,
        "estimates": {n: [result.values[n], result.stderr[n]] for n in result.free},
        "warnings": outcome["warnings"], "converged": result.converged,
        "wall_time_s": wall, "stages": result.stages,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=float, nargs="+", default=[0.005, 0.035], metavar="RAD")
    parser.add_argument("--free-n", action="store_true", help="estimate n too")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--amplitude", type=float, default=None, metavar="RAD",
                        help="peak angle of the excitation (default: identification_excitation's)")
    parser.add_argument("--duration", type=float, default=60.0, metavar="S",
                        help="length of each synthetic log (default 60 s, the issue's)")
    parser.add_argument("--tracking-log", action="store_true",
                        help="also estimate from a closed-loop log (the controller on the nominal model "
                             "tracking the sine), as long as the excitation log")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    runs = [round_trip(noise, fix_n=not args.free_n, seed=args.seed, amplitude=args.amplitude,
                       duration=args.duration, tracking=args.tracking_log)
            for noise in args.noise]
    if args.json:
        print(json.dumps({"round_trips": runs}, default=float))
        return 0
    for r in runs:
        print(f"noise {r['noise_rad']} rad (n {'fixed' if r['n_fixed'] else 'free'}): "
              f"validation RMSE {r['validation_rmse_rad']:.5f} rad = {r['validation_rmse_over_noise']:.3f} x noise "
              f"(nominal {r['nominal_validation_rmse_rad']:.5f}); elastic moment {100 * r['elastic_moment_error']:.1f} % "
              f"(nominal {100 * r['nominal_elastic_moment_error']:.1f} %); hysteretic moment "
              f"{100 * r['hysteretic_moment_error']:.1f} % (nominal {100 * r['nominal_hysteretic_moment_error']:.1f} %); "
              f"max |estimate - truth|/stderr {r['max_sigma_distance']:.2f}; controller RMSE ratio "
              f"{r['controller_rmse_ratio']:.3f} ({r['controller_rmse_identified_rad']:.3g} vs "
              f"{r['controller_rmse_true_model_rad']:.3g} rad); {r['wall_time_s']:.1f} s")
        for n, (v, se) in r["estimates"].items():
            print(f"    {n:6s} {v:.5g} +- {se:.3g}  ({r['sigma_distances'][n]:+.2f} sigma)")
        for w in r["warnings"]:
            print(f"    warning: {w}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
