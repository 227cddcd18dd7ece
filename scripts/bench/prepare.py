"""Dense clumped specimens for the benchmarks, made with our engine from cases.clumped_specimen
(which places clumps apart, without contacts): frictionless deposition under a strong
artificial gravity, then (dense_case) a slow servo of the top wall to a target stress. The
state is written back as a case, so that both engines time the same dense packing."""
from rockfill.engines import rockfill_case_runner, case_format


def _export(S, case, bench_steps, top_velocity):
    out = rockfill_case_runner.scene_to_case(S, case, bench_steps, {3: top_velocity})
    out["record_every"] = bench_steps
    return out


def _frictionless(S):
    for m in range(S.nMaterials):
        mat = S.material(m)
        mat.mu = 0.0
        S.setMaterial(m, mat)


def _deposit(S, gravity, steps):
    """Let the clumps fall onto the bottom wall under a strong artificial gravity (fast)."""
    S.setWallVelocity(3, 0.0, 0.0)
    S.engines[-1].gravity = (0.0, -gravity)
    S.run(steps)


def deposited_case(n_clumps=1500, scale=1.0, seed=0, gravity=2000.0, bench_steps=500, deposit_steps=30000):
    """Clumps deposited under a strong gravity (kept on in the returned case), for the cost
    per disk-step at several sizes: the same state type whatever the size."""
    case = case_format.clumped_specimen(n_clumps=n_clumps, scale=scale, seed=seed, steps=bench_steps)
    S, _, _ = rockfill_case_runner.build_scene(case)
    _frictionless(S)
    _deposit(S, gravity, deposit_steps)
    out = _export(S, case, bench_steps, (0.0, 0.0))
    out["gravity"] = [0.0, -gravity]
    return out


def dense_case(n_clumps=1500, scale=1.0, seed=0, target_stress=100e3, bench_steps=2000, max_steps=400000,
               progress=None):
    case = case_format.clumped_specimen(n_clumps=n_clumps, scale=scale, seed=seed, steps=bench_steps)
    S, _, _ = rockfill_case_runner.build_scene(case)
    # Frictionless preparation gives a dense packing (as the study's preparation does).
    _frictionless(S)
    left, right, bottom, top = range(4)
    side = S.wallPoint(right)[0] - S.wallPoint(left)[0]
    _deposit(S, 2000.0, 30000)
    S.engines[-1].gravity = (0.0, 0.0)
    # 2. Bring the top wall onto the packing and hold the target stress with a slow servo.
    ytop = float((S.diskPositions()[:, 1] + S.diskRadii()).max())
    S.setWallPoint(top, 0.0, ytop)
    speed = 0.01 * side / (20000 * S.dt)
    steady = 0
    while S.iter < max_steps:
        S.run(500)
        w = S.wallPoint(right)[0] - S.wallPoint(left)[0]
        sv = S.wallForce(top)[1] / w
        if progress:
            progress(S.iter, sv, 0.0)
        S.setWallVelocity(top, 0.0, -speed * max(-1.0, min(1.0, 1.0 - sv / target_stress)))
        steady = steady + 1 if abs(sv / target_stress - 1.0) < 0.2 else 0
        if steady >= 10:
            break
    else:
        raise RuntimeError(f"benchmark preparation did not reach {target_stress} Pa in {max_steps} steps")
    S.setWallVelocity(top, 0.0, 0.0)
    S.setWallVelocity(right, 0.0, 0.0)
    S.run(2000)
    return _export(S, case, bench_steps, (0.0, -0.01))
