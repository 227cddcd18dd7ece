"""Preparation and the equilibrium policy: servo-then-hold on a model system, the isotropic
5 kPa preparation, per-test preparation bond stiffness (docs/oedometer.md)."""
import json
import os
import subprocess
import sys

import pytest

from rockfill import equilibrium, params, specimen_cache

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class Creeping:
    """A model packing: while servoed the wall stress climbs to the target; while held it relaxes
    by `relax` of the way to `floor` per step and the unbalanced force decays by `decay`."""

    def __init__(self, target, floor, relax=0.0, decay=0.99):
        self.sigma, self.target, self.floor, self.relax, self.decay = 0.0, target, floor, relax, decay
        self.unb, self.held, self.log = 1.0, False, []

    def run(self, n):
        for _ in range(n):
            if self.held:
                self.sigma += self.relax * (self.floor - self.sigma)
                self.unb *= self.decay
            else:
                self.sigma += 0.01 * (self.target - self.sigma)
                self.unb = 1.0  # the moving walls agitate the packing
        self.log.append(self.held)

    def hold(self, flag):
        self.held = flag


def policy(m, max_steps=200_000):
    return equilibrium.servo_then_hold(m.run, lambda: m.sigma, lambda: m.unb, m.hold, m.target, 0.01, 0.01,
                                       max_steps, chunk=100)


def test_servo_then_hold_converges_only_with_the_walls_held():
    m = Creeping(5e3, floor=5e3)  # a jammed packing: holding keeps the stress
    steps, ok = policy(m)
    assert ok and m.log[-1] is True  # the converging chunk ran with the walls held
    assert not m.held  # the servo has the walls again on return
    # While servoed the unbalanced force stays at 1, so convergence needed held chunks.
    assert sum(m.log) >= 5 and steps < 200_000


def test_servo_then_hold_resumes_the_servo_when_the_packing_creeps_away():
    m = Creeping(5e3, floor=0.0, relax=0.02)  # never jammed: holding lets the stress fall to 0
    steps, ok = policy(m, max_steps=50_000)
    assert not ok and steps == 50_000
    switches = sum(a != b for a, b in zip(m.log, m.log[1:]))
    assert switches > 10  # hold, creep out of tolerance, servo, hold, ...
    assert not m.held


def test_servo_then_hold_bad_arguments():
    m = Creeping(5e3, 5e3)
    with pytest.raises(ValueError, match="tolerance"):
        equilibrium.servo_then_hold(m.run, lambda: 0.0, lambda: 0.0, m.hold, 5e3, 0.0, 0.01, 100)


def test_preparation_is_isotropic_and_records_its_bond_stiffness(small_specimen):
    p, spec, _ = small_specimen
    sv, sh = spec.header["preparation_stress"]
    target = p["preparation"]["stress"]
    # Both wall pairs servo to the target (lateral walls too), and end within the servo's band.
    assert abs(sv - target) <= 0.1 * target and abs(sh - target) <= 0.1 * target
    assert spec.header["preparation_bond_stiffness"] == p["preparation"]["bond_stiffness"]
    x0, x1, _, _ = spec.box()
    assert x1 - x0 < p["box"]["width"] * 0.05 ** 0.5  # the lateral walls moved in


def test_specimen_cache_key_covers_the_preparation_bond_stiffness(tmp_path):
    p = params.load_study()
    a = specimen_cache.specimen_path(p, 0.05, 1, str(tmp_path))
    b = specimen_cache.specimen_path(p, 0.05, 1, str(tmp_path), bond_stiffness=0.95e8)
    c = specimen_cache.specimen_path(p, 0.05, 1, str(tmp_path), bond_stiffness=1.1e8)
    assert len({a, b, c}) == 3 and "_kb9.5e+07_" in b


def test_prep_per_test_needs_the_test_in_the_table(tmp_path):
    d = json.load(open(os.path.join(params.PROTOCOLS, "DU50.1.json")))
    d["name"] = "MINE.1"
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(d))
    r = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "oedometer.py"), "--test", str(f),
                        "--prep-per-test", "--out", str(tmp_path / "o"), "--quiet"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "MINE.1" in r.stderr and "bond_stiffness_by_test" in r.stderr
    assert not (tmp_path / "o").exists()
