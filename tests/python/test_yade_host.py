"""The module imports and runs inside stock YADE's interpreter (yade-double), not only in
/usr/bin/python3."""
import subprocess
import textwrap


def test_rockfill_runs_inside_yade(yade, tmp_path):
    script = tmp_path / "inside.py"
    script.write_text(textwrap.dedent("""
        import rockfill as rf
        from yade import O  # the stock YADE scene exists alongside ours
        S = rf.Scene()
        m = S.addMaterial(rf.FrictMat(density=2000, kn=1e6, ks=1e6, mu=0.5))
        S.addDisk(0.0, 0.0, 0.01, m)
        S.addDisk(0.0205, 0.0, 0.01, m)
        S.setBodyVelocity(0, 0.5, 0.0, 0.0)
        S.engines = rf.defaultEngines(damping=0.0)
        S.dt = 0.1 * S.criticalDt()
        S.run(2000)
        v = S.bodyVelocities()
        print("RESULT", v[0, 0], v[1, 0], len(O.bodies))
    """))
    r = subprocess.run([yade, "-n", "-x", str(script)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")][0]
    v0, v1, nyade = line.split()[1:]
    # Equal masses, head-on, elastic: the velocities swap.
    assert abs(float(v0)) < 1e-3 and abs(float(v1) - 0.5) < 1e-3
    assert int(nyade) == 0
