#!/usr/bin/env python3
"""Identify an arm on the rig emulator: excitation, validation run, identification, check.

1. Runs ``hil_experiment.py --emulator --controller open-loop`` for 60 s: the
   default identification excitation through the real serial path
   (pseudo-terminals), 40 Hz tracker frames with the emulator's tracker
   noise (0.035 rad per axis by default), against an emulated arm whose
   parameters differ from the nominal ones (``other_arm.toml``);
2. runs the observer-based controller on the paper's sine for 30 s (a
   closed-loop log, for validation);
3. runs ``identify.py`` on the first log with the second as validation
   (``--fix n=3``) and prints the validation RMSE next to the nominal model's
   and the emulator's angle noise (estimated here from its noise model:
   the in-plane part of the per-axis orientation noise, and the error of the
   rest pose the host averages from 40 frames).

``--config`` defaults to ``emulator.toml`` (longer timing limits for a
busy machine, see that file). :func:`identify_on_emulator` does it all and
returns the figures (the tests call it). Usage::

    python3 examples/identification/run_emulator.py [--out DIR] [--noise-rad RAD]
"""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Optional

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def angle_noise(noise_rad: float, samples: int = 20000, seed: int = 1) -> float:
    """Standard deviation of the in-plane bending angle the host sees for the emulator's noise."""
    import numpy as np

    from softarm.rig.orientation import bending_angle, from_axis_angle, multiply

    rng = np.random.default_rng(seed)
    rest = np.array([1.0, 0.0, 0.0, 0.0])

    def noisy():
        rotation = rng.normal(0.0, noise_rad, 3)
        angle = float(np.linalg.norm(rotation))
        return multiply(rest, from_axis_angle(rotation, angle))

    values = np.array([bending_angle(noisy(), rest, 0.0) for _ in range(samples)])
    return float(np.sqrt(np.mean(values ** 2)) * math.sqrt(1.0 + 1.0 / 40.0))


def run(cmd, quiet: bool = False) -> dict:
    """Run a project script with this Python; its ``--json`` object (exit on failure)."""
    if not quiet:
        print("+", " ".join(str(c) for c in cmd), flush=True)
    done = subprocess.run([sys.executable] + [str(c) for c in cmd], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{Path(str(cmd[0])).name} failed ({done.returncode}): {done.stderr.strip()}")
    return json.loads(done.stdout)


def identify_on_emulator(out: Path, noise_rad: Optional[float] = None, config: Path = HERE / "emulator.toml",
                         plant_file: Path = HERE / "other_arm.toml", plots: bool = True,
                         quiet: bool = False) -> dict:
    """Excitation and validation runs on the emulator, then the identification; the figures.

    Parameters
    ----------
    out : Path
        Folder of the three results (``excitation/``, ``validation/``, ``identified/``).
    noise_rad : float, optional
        Tracker noise per axis [rad] (default: the emulator's own).
    config, plant_file : Path
        Host configuration, and the emulated arm's parameter file.
    plots : bool
        Write the identification's plots.

    Returns
    -------
    dict
        ``validation_rmse_rad``, ``nominal_validation_rmse_rad``, ``angle_noise_rad``
        (the bending-angle noise the host sees), ``noise_rad``, ``wall_time_s``
        (identification), ``warnings``, ``parameters``.
    """
    from softarm.rig.config import EmulatorConfig

    noise_rad = EmulatorConfig().noise_rad if noise_rad is None else float(noise_rad)
    emulator = [f"--emulator-arg=--plant-file={plant_file}", f"--emulator-arg=--noise-rad={noise_rad}"]
    hil = [ROOT / "scripts" / "hil_experiment.py", "--emulator", "--config", config, "--json", "--no-plots"]
    run(hil + emulator + ["--controller", "open-loop", "--reference", "sine", "--duration", "60",
                          "--out", out / "excitation"], quiet)
    run(hil + emulator + ["--controller", "observer", "--reference", "sine", "--duration", "30",
                          "--out", out / "validation"], quiet)
    report = run([ROOT / "scripts" / "identify.py", out / "excitation" / "timeseries.csv",
                  "--validate", out / "validation" / "timeseries.csv", "--fix", "n=3",
                  "--out", out / "identified", "--json"] + ([] if plots else ["--no-plots"]), quiet)
    return {"validation_rmse_rad": report["validation_rmse_rad"],
            "nominal_validation_rmse_rad": report["nominal_validation_rmse_rad"],
            "angle_noise_rad": angle_noise(noise_rad), "noise_rad": noise_rad,
            "wall_time_s": report["wall_time_s"], "warnings": report["warnings"],
            "parameters": report["parameters"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/identification-emulator"))
    parser.add_argument("--config", type=Path, default=HERE / "emulator.toml")
    parser.add_argument("--plant-file", type=Path, default=HERE / "other_arm.toml",
                        help="parameters of the emulated arm")
    parser.add_argument("--noise-rad", type=float, default=None,
                        help="tracker noise per axis [rad] (default: the emulator's, 0.005)")
    args = parser.parse_args()
    try:
        r = identify_on_emulator(args.out, args.noise_rad, args.config, args.plant_file)
    except RuntimeError as exc:
        sys.exit(str(exc))
    print(f"validation RMSE {r['validation_rmse_rad']:.4f} rad = "
          f"{r['validation_rmse_rad'] / r['angle_noise_rad']:.3f} x the emulator's angle noise "
          f"({r['angle_noise_rad']:.4f} rad); nominal model {r['nominal_validation_rmse_rad']:.4f} rad; "
          f"identified in {r['wall_time_s']:.1f} s; results in {args.out}")
    for warning in r["warnings"]:
        print(f"warning: {warning}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
