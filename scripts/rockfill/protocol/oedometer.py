"""The oedometer test (docs/oedometer.md) on our engine: a protocol of stages on a saved specimen,
run by the protocol driver (rockfill.protocol.driver.run_protocol, one stage at a time by
run_stage) with our engine behind its adapter (rockfill.engines.rockfill_engine), the curve,
bond breaks, grain sizes and force chains written as they come (rockfill.protocol.outputs,
docs/run-outputs.md)."""
import math
import os
import time

from rockfill.common.progress import Progress
from rockfill.engines.rockfill_engine import RockfillOedometer
from rockfill.protocol import driver
from rockfill.protocol.outputs import CURVE_COLUMNS, read_curve

__all__ = ["CURVE_COLUMNS", "RateError", "check_quasi_static", "density_scaling_summary", "inertial_number",
           "read_curve", "run", "summary"]


class RateError(ValueError):
    """A density scaling or wall speed outside the quasi-static range (the run is refused)."""


def inertial_number(p: dict, scale: float, stress: float) -> float:
    """The inertial number of the loading, I = strain rate x d x sqrt(f rho / sigma): both walls at
    loading.wall_speed over the nominal height (box.height x sqrt(scale)), d the mean grain
    diameter of the radius distribution, f the density scaling, rho the density and sigma the
    stress (docs/oedometer.md, rate independence). From the parameters alone, so that a run can
    be refused before anything is built or written."""
    L, g = p["loading"], p["grains"]
    lo, hi = g["radius_min"], g["radius_max"]
    mean_r = (hi - lo) / math.log(hi / lo) if g["radius_distribution"] == "log-uniform" and hi > lo else 0.5 * (lo + hi)
    rate = 2.0 * L["wall_speed"] / (p["box"]["height"] * math.sqrt(scale))
    return rate * 2.0 * mean_r * math.sqrt(L["density_scaling"] * p["density"] / stress)


def check_quasi_static(p: dict, scale: float, protocol: dict) -> None:
    """Refuse a density scaling or wall speed whose inertial number at the lowest stress the walls
    are driven to exceeds loading.max_inertial_number (RateError naming both parameters)."""
    L = p["loading"]
    low = min([protocol["initial"]["stress"]] + [s["stress"] for s in protocol["stages"] if "stress" in s])
    i = inertial_number(p, scale, low)
    if i > L["max_inertial_number"]:
        raise RateError(
            f"loading.density_scaling = {L['density_scaling']:g} with loading.wall_speed = {L['wall_speed']:g} m/s gives an "
            f"inertial number I = {i:.3g} at {low / 1e3:g} kPa, above loading.max_inertial_number = "
            f"{L['max_inertial_number']:g} (the range where the curve was checked rate independent, docs/oedometer.md); "
            f"lower the density scaling (I grows as its square root) or the wall speed")
    return i


def density_scaling_summary(p: dict, scale: float, protocol: dict, applied: bool = True) -> dict:
    """The manifest's density_scaling: the factor on the inertial masses and the inertial number
    at the seating stress. applied=False: an engine that runs true masses (the stock-YADE
    reference), whose factor is 1."""
    stress = protocol["initial"]["stress"]
    if applied:
        return {"test": p["loading"]["density_scaling"], "inertial_number_at_seating": inertial_number(p, scale, stress),
                "note": "inertial masses x f in every stage (PFC's density scaling); weight unscaled, and there is "
                        "no gravity"}
    true_masses = dict(p, loading=dict(p["loading"], density_scaling=1.0))
    return {"test": 1.0, "inertial_number_at_seating": inertial_number(true_masses, scale, stress),
            "note": "true masses: this engine applies no density scaling (loading.density_scaling is not used); "
                    "there is no gravity"}


def run(spec, p: dict, protocol: dict, outdir: str, effects: dict | None = None, threads: int | None = None,
        snapshot_stages: list | None = None, max_stage_steps: int = 2_000_000, progress: bool = True,
        specimen_path: str | None = None, seed: int | None = None, log=print, checkpoint_every_steps: int | None = None,
        checkpoint_every_s: float | None = None, resume: bool = False) -> list:
    """Run a protocol; returns the curve rows. Output files appear in `outdir` as stages end.
    checkpoint_every_steps / checkpoint_every_s: save a checkpoint (outdir/checkpoint.rfck) that
    often; resume: continue from it, bit-identically (docs/checkpoint.md)."""
    t0 = time.perf_counter()
    scale = spec.header.get("scale", 1.0)
    check_quasi_static(p, scale, protocol)  # before anything is written
    os.makedirs(outdir, exist_ok=True)
    engine = RockfillOedometer(spec, p, effects=effects, threads=threads, max_stage_steps=max_stage_steps, log=log)
    stages, init = protocol["stages"], protocol["initial"]
    bar = Progress(len(stages) + 1, protocol["name"], force=progress)

    def report(index, row):
        if index == 0:
            bar.update(1, f"seating {init['stress'] / 1e3:.0f} kPa, e0 = {row['e']:.4f}")
        else:
            bar.update(index + 1, f"stage {index}/{len(stages)} {row['phase']} {row['sigma_v_kPa']:7.1f} kPa "
                                  f"e {row['e']:.4f} broken {row['broken_bonds']}")
    try:
        return driver.run_protocol(engine, spec, p, protocol, outdir, seed=seed, specimen_path=specimen_path,
                                   snapshot_stages=snapshot_stages, max_stage_steps=max_stage_steps,
                                   checkpoint_every_steps=checkpoint_every_steps, checkpoint_every_s=checkpoint_every_s,
                                   resume=resume, report=report, log=log, started=t0,
                                   manifest_extra={"density_scaling": density_scaling_summary(p, scale, protocol)})
    finally:
        bar.close()


def summary(rows: list, n_bonds: int) -> dict:
    """The numbers the study reports, from a curve."""
    load = [r for r in rows if r["phase"] == "loading"]
    peak = max(rows, key=lambda r: r["target_kPa"])
    after = rows[rows.index(peak):]
    unload = [r for r in after if r["phase"] == "unloading"]
    return {"e0": rows[0]["e"], "e0_envelope": rows[0]["e_envelope"], "e_peak": peak["e"], "eps_peak": peak["eps_v"],
            "broken_fraction_at_peak": peak["broken_fraction"],
            "broken_during_unloading": (unload[-1]["broken_bonds"] - peak["broken_bonds"]) if unload else 0,
            "e_after_unloading": unload[-1]["e"] if unload else math.nan,
            "irrecoverable_eps": unload[-1]["eps_v"] if unload else math.nan,
            "loading_stages": len(load), "bonds": n_bonds}
