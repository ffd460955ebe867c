"""Imports the bindings, plans and tracks the default mission, steps the controller (run by CTest)."""
import math
import sys
import time

import numpy as np

import quadjoule as qj


def main() -> int:
    p = qj.Params()
    assert abs(p.hover_power - 692.1) < 0.1, p.hover_power
    plan = qj.plan(p, tolerance=1e-5)
    assert plan.status == "solved", plan.message
    assert abs(plan.tf - 3.5482) < 2e-3 and abs(plan.energy - 3293.5) < 1.0, (plan.tf, plan.energy)
    table = plan.table(0.01)
    assert isinstance(table, np.ndarray) and table.shape[1] == len(qj.plan_columns())
    assert np.allclose(table[-1, 1:4], [10, 25, 15], atol=1e-6)
    r = qj.track(plan)
    m = r["metrics"]
    assert m["rms_pos_err_m"] <= 0.02 and m["completion_time_s"] <= plan.tf + 0.3, m
    assert r["series"].shape == (m["control_steps"], len(r["columns"]))
    c = qj.Controller(plan)
    out = c.step(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.full(4, p.hover_speed))
    cmd = out["rotor_speed_cmd"]
    assert out["status"] == 0 and cmd.shape == (4,) and all(math.isfinite(v) for v in cmd)
    bad = c.step(np.zeros(3), np.zeros(3), np.array([math.nan, 0, 0]), np.zeros(3), np.full(4, p.hover_speed))
    assert bad["status"] == -1 and np.array_equal(bad["rotor_speed_cmd"], cmd)
    # Re-planning by hand: from the plan's own state at 1.5 s, for a plan that starts at 1.8 s.
    rp = qj.Replanner(plan)
    assert rp.poll() == "idle"
    x = plan.state(1.5)
    assert rp.request(x[0:3], x[3:6], x[6:9], x[9:12], x[12:16], 1.5, 1.8)
    assert not rp.request(x[0:3], x[3:6], x[6:9], x[9:12], x[12:16], 1.5, 1.8)  # busy
    status = rp.poll()
    while status == "solving":
        time.sleep(0.001)
        status = rp.poll()
    assert status == "ready", status
    c2 = qj.Controller(plan)
    assert rp.switch(c2) and rp.poll() == "idle"
    assert abs(rp.plan_duration - (plan.tf - 1.8)) < 0.01, rp.plan_duration
    # A plan is flown on the parameters it was solved on; other ones given are refused, naming the key.
    heavy = qj.Params()
    heavy.mass = 0.8
    hp = qj.plan(heavy, tolerance=1e-3)
    qj.Controller(hp)
    try:
        qj.Controller(hp, params=p)
        raise AssertionError("a controller on other parameters than the plan's was made")
    except RuntimeError as e:
        assert "vehicle.mass" in str(e), str(e)
    print(f"python: tf {plan.tf:.4f} s, E {plan.energy:.2f} J, tracked RMS {m['rms_pos_err_m'] * 100:.4f} cm")
    print("1 passed, 0 failed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
