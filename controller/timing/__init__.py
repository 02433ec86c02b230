"""Path timing: the reference indexed by a path parameter s (nominal seconds) that advances at
a rate s_dot in [0, 1] chosen from the joint limits. `jointpath` turns the path into joints
(closed-form IK), `topp` plans s_dot with TOPP-RA, `law` makes the plan, `servo` the lead the
actuators need along it, `step` advances s online in the control loop. See
docs/path-timing.md."""
