"""Cycling to equilibrium at a target wall stress: servo, then hold (docs/oedometer.md).

A servo that keeps chasing its target never lets a stiff packing come to rest: every wall move
re-agitates it, and a frictionless or loose packing creeps at the edge of the deadband for
ever. So the walls move only while the stress is off target; once it is within tolerance they
stop and the packing settles with the walls fixed. If settling takes the stress out of the
tolerance, the servo takes over again. A stage is in equilibrium when, with the walls held,
the stress is within tolerance and the unbalanced-force ratio below its threshold.

The same policy drives our engine and the stock-YADE reference (engine-neutral callbacks).

SERVO_STEP_GAIN is the oedometer servo's step limit, shared by both too: a wall never moves in
one step more than SERVO_STEP_GAIN x |target - wall stress| x wall length / (sum of kn of the
wall's touching contacts), the step that would cancel that share of the error if only the
wall's own contacts deformed (our OedometerServo.stepGain, set from it by
rockfill.protocol.oedometer; the stock-YADE reference's servo, rockfill.engines.yade_oedometer)."""

SERVO_STEP_GAIN = 0.5


def servo_then_hold(run, stress, unbalanced, hold, target, tolerance, threshold, max_steps, chunk=1000,
                    on_chunk=None, resume=None, at_rest=True):
    """Run chunks of `chunk` steps until equilibrium at `target` or `max_steps`; with
    at_rest=False, until the stress is within the tolerance (the target reached at the loading
    rate, the walls not held for the packing to come to rest).

    run(n): advance n steps; stress(): current wall stress; unbalanced(): force ratio;
    hold(flag): True stops the walls, False hands them back to the servo.
    on_chunk(steps, held): called after each chunk (a checkpoint may be taken there);
    resume=(steps, held): continue a call from a state restored as it was at such an on_chunk.
    Returns (steps, converged); the servo is active again on return."""
    if tolerance <= 0 or threshold <= 0 or chunk < 1:
        raise ValueError(f"tolerance = {tolerance}, threshold = {threshold}, chunk = {chunk}: must be > 0")
    band = tolerance * max(abs(target), 1.0)
    steps, held = (0, False) if resume is None else (int(resume[0]), bool(resume[1]))
    hold(held)
    pending = resume is not None  # a resumed call re-enters just after its last on_chunk
    try:
        while pending or steps < max_steps:
            if not pending:
                n = min(chunk, max_steps - steps)
                run(n)
                steps += n
            within = abs(stress() - target) <= band
            if on_chunk and not pending:
                on_chunk(steps, held)
            pending = False
            if within and (not at_rest or (held and unbalanced() < threshold)):
                return steps, True
            if within != held:
                held = within
                hold(held)
        return steps, False
    finally:
        hold(False)
