"""Our engine behind the protocol driver's EngineAdapter (rockfill.protocol.driver): a specimen
in the oedometer, with the servo, the suction map, the stability guard and the checkpoints
(docs/oedometer.md, docs/checkpoint.md).

    oed = RockfillOedometer(spec, p)
    oed.set_relative_humidity(0.5); oed.set_bond_strength("preparation")
    steps, converged = oed.equilibrate(5e3)
"""
import rockfill as rf

from rockfill.inputs import params
from rockfill.protocol import checkpoint, equilibrium, forcechains, holds
from rockfill.protocol.driver import ForceNetwork, StageMeasurements
from rockfill.specimen import grain_contacts
from rockfill.specimen.builder import BOTTOM, LEFT, RIGHT, TOP

BOND_STRENGTHS = ("preparation", "test")


def suction_map(spec, p: dict):
    """The study's bond stiffness per test, placed at each test's suction (Kelvin, 20 C), as the
    law's stress per displacement."""
    pts = []
    for name, k in p["bond_stiffness_by_test"].items():
        rh = params.load_protocol(name)["initial"]["relative_humidity"]
        pts.append((rf.kelvinSuction(rh), spec.bond_stiffness(p, k)))
    pts.sort()
    return rf.SuctionStiffnessMap.table([q[0] for q in pts], [q[1] for q in pts])


class RockfillOedometer:
    """A specimen in the oedometer on our engine, ready to run stages (driver.EngineAdapter)."""

    name = "rockfill"

    def __init__(self, spec, p, effects=None, threads=None, max_stage_steps=2_000_000, log=print):
        self.spec, self.p = spec, p
        self.log = log
        self.max_stage_steps = int(max_stage_steps)
        S, walls = spec.scene(p, stage="test", threads=threads)
        self.S, self.walls = S, walls
        S.setSuctionMap(suction_map(spec, p))
        if effects:
            S.setEffect(**effects)
        L = p["loading"]
        self.servo = rf.OedometerServo(topWall=walls[TOP], bottomWall=walls[BOTTOM], leftWall=walls[LEFT],
                                       rightWall=walls[RIGHT], targetStress=0.0, maxVelocity=L["wall_speed"],
                                       band=L["servo_band"], deadband=0.5 * L["stress_tolerance"],
                                       stepGain=equilibrium.SERVO_STEP_GAIN)
        eng = rf.defaultEngines(damping=L["damping"], timeStepper=0.5)
        S.engines = eng[:-1] + [self.servo, eng[-1], rf.StabilityGuard()]  # guard: docs/checkpoint.md
        S.densityScaling = L["density_scaling"]
        S.dt = 0.5 * S.criticalDt()
        self.solid, self.envelope = spec.solid_area(), spec.envelope_area()
        self.bonds0 = S.nIntactBonds
        self.checkpoints = None  # a checkpoint.RunCheckpoints once attach_checkpoints made one

    # ---- measurements
    def height(self):
        return self.S.wallPoint(self.walls[TOP])[1] - self.S.wallPoint(self.walls[BOTTOM])[1]

    def width(self):
        return self.S.wallPoint(self.walls[RIGHT])[0] - self.S.wallPoint(self.walls[LEFT])[0]

    def void_ratio(self):
        """e on the sub-disks."""
        return (self.width() * self.height() - self.solid) / self.solid

    def envelope_void_ratio(self):
        """e on the grains' envelopes (their exo-disks)."""
        return (self.width() * self.height() - self.envelope) / self.envelope

    def sigma_v(self):
        return self.servo.verticalStress(self.S)

    def box(self):
        S, w = self.S, self.walls
        return (S.wallPoint(w[LEFT])[0], S.wallPoint(w[RIGHT])[0], S.wallPoint(w[BOTTOM])[1], S.wallPoint(w[TOP])[1])

    def measure(self) -> StageMeasurements:
        S = self.S
        fr = S.fragments()
        return StageMeasurements(sigma_v=self.sigma_v(), sigma_h=self.servo.lateralStress(S), height=self.height(),
                                 e=self.void_ratio(), e_envelope=self.envelope_void_ratio(), intact_bonds=S.nIntactBonds,
                                 coordination=S.coordinationNumber(), unbalanced=S.unbalancedForce(), sim_time=S.time,
                                 lab_time=S.labTime, suction=S.suction,
                                 contacts=grain_contacts.of_scene(S, self.walls), fragment_grain=fr["grain"],
                                 fragment_diameter=fr["diameter"])

    def force_network(self) -> ForceNetwork:
        return ForceNetwork(forcechains.snapshot(self.S), forcechains.disks(self.S), self.box())

    def break_events(self) -> dict:
        return self.S.breakEvents()

    def manifest(self) -> dict:
        return {"effects": self.S.effectValues(), "threads": rf.numThreads(), "steps": self.S.iter}

    # ---- running
    def begin_stage(self, stage: int) -> None:
        self.S.stage = stage

    def set_relative_humidity(self, rh: float) -> None:
        self.S.setRelativeHumidity(rh)

    def equilibrate(self, target: float) -> tuple:
        """Servo, then hold, at `target` Pa until in equilibrium (or the step cap): docs/oedometer.md."""
        S, L = self.S, self.p["loading"]
        self.servo.targetStress = target

        def call(**hooks):  # on_chunk, resume: the checkpoints' (checkpoint.py)
            return equilibrium.servo_then_hold(S.run, self.sigma_v, S.unbalancedForce, self.hold, target,
                                               L["stress_tolerance"], L["unbalanced_force"], self.max_stage_steps,
                                               at_rest=L["stage_end"] == "equilibrium", **hooks)
        return self.checkpoints.call(call) if self.checkpoints else call()

    def hold(self, flag: bool) -> None:
        self.servo.active = not flag

    def set_bond_strength(self, which: str) -> None:
        """The bonds' strength of the preparation (during the seating, which ends the study's
        preparation at 5 kPa: no bond broke there) or of the test (from the first stage on)."""
        if which not in BOND_STRENGTHS:
            raise ValueError(f"bond strength {which!r}: allowed {', '.join(map(repr, BOND_STRENGTHS))}")
        s = self.spec.bond_strength(self.p, self.p[which]["bond_strength"])
        self.S.setBondProperties(-1, -1, s, s)

    def advance_lab_time(self, hours: float) -> int:
        """Advance lab time by the stage's duration: with E2 on, as a hold (log-spaced lab-time
        increments with re-equilibration at the current target), else in one go. Returns the
        steps of the re-equilibrations."""
        if hours <= 0:
            return 0
        if self.S.effects.corrosionRate > 0:
            target = self.servo.targetStress
            steps = [0]

            def settle(S):
                steps[0] += self.equilibrate(target)[0]
            holds.hold(self.S, hours * 3600.0, first=min(60.0, hours * 3600.0), per_decade=4, equilibrate=settle,
                       **(self.checkpoints.hold_hooks() if self.checkpoints else {}))
            return steps[0]
        self.S.advanceLabTime(hours * 3600.0)
        return 0

    def attach_checkpoints(self, outdir: str, identity: dict, record, every_steps=None, every_s=None,
                           log=print):
        self.checkpoints = checkpoint.RunCheckpoints(self.S, record, outdir, identity, every_steps, every_s, log)
        return self.checkpoints

    def finish(self) -> None:
        pass
