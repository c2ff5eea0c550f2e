"""The Python module `pdamp` against closed forms, the command line and its own bounds.

Run by CTest with the python3 the module was built for, PYTHONPATH at the module, PDAMP_BINARY
at the command line's binary (tests/CMakeLists.txt). Short windows keep it to seconds.
"""

import copy
import json
import math
import os
import signal
import subprocess
import tempfile
import threading
import time
import unittest

import numpy as np

import pdamp

# The quick-start structure with zeta = 0.05, so the start-up transient decays by e^-6 within the
# 20 transient periods and a 60-period window reads the steady state without settling.
DESIGN = {
    "name": "python-test",
    "structure": {"mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.05},
    "excitation": {"amplitude": 1.0e-3},
    "container": {"length": 0.030, "width": 0.030, "height": 0.030},
    "particles": {"count": 4, "diameter": 0.0073, "density": 7800},
    "contact": {"restitution": 0.75, "friction": 0.05, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5},
    "simulation": {"periods": 60, "transient_periods": 20, "settle_periods": 0, "seed": 1,
                   "replicates": 2, "points": 5},
    "search": {
        "material": "fixed",
        "length": [0.012, 0.030],
        "counts": [2],
        "max_evals": 3,
        "presample": 2,
        "confirm_replicates": 0,
        "confirm_candidates": 1,
        "simulation": {"periods": 24, "transient_periods": 12, "replicates": 1},
        "peak": {"grid": 3, "max_points": 1, "sharp_points": 0},
        "robustness": {"max_evals": 2, "amplitude": False},
        "report": {"curve_points": 3},
    },
}


def design(**sections):
    """DESIGN with some keys of its sections replaced: design(particles={"count": 0})."""
    d = copy.deepcopy(DESIGN)
    for section, values in sections.items():
        d[section].update(values)
    return d


class Load(unittest.TestCase):
    def test_dict_and_file_give_the_same_numbers(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "design.json")
            with open(path, "w") as f:
                json.dump(DESIGN, f)
            from_file = pdamp.simulate(path, set=["simulation.periods=30", "simulation.transient_periods=10"])
            from_dict = pdamp.simulate(DESIGN, set=["simulation.periods=30", "simulation.transient_periods=10"])
            loaded = pdamp.simulate(pdamp.load(path, set=["simulation.periods=30"]),
                                    set=["simulation.transient_periods=10"])
            for key in ("sigma_x", "sigma_x_stderr", "sigma_x0", "eme", "steps", "seeds", "frequency_hz"):
                self.assertEqual(from_file[key], from_dict[key], key)
                self.assertEqual(from_file[key], loaded[key], key)
            self.assertGreater(from_file["impacts"]["total"], 0)
            # A file's answer carries the command line that reproduces it; a dict's has none.
            self.assertIn("--set 'simulation.periods=30'", loaded["reproduce"])
            self.assertNotIn("reproduce", from_dict)
            # The command line gives the same numbers: the module drives the same library.
            binary = os.environ.get("PDAMP_BINARY")
            if binary:
                out = subprocess.run([binary, "simulate", path, "--set", "simulation.periods=30", "--set",
                                      "simulation.transient_periods=10", "--json"],
                                     check=True, capture_output=True, text=True).stdout
                cli = json.loads(out)
                self.assertEqual(cli["sigma_x"], from_file["sigma_x"])
                self.assertEqual(cli["reproduce"], from_file["reproduce"])

    def test_sweep_agrees_with_the_command_line(self):
        binary = os.environ.get("PDAMP_BINARY")
        if not binary:
            self.skipTest("PDAMP_BINARY is not set")
        sets = ["simulation.periods=30", "simulation.transient_periods=10"]
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "design.json")
            with open(path, "w") as f:
                json.dump(DESIGN, f)
            args = [a for s in sets for a in ("--set", s)]
            cli = json.loads(subprocess.run([binary, "sweep", path, "--points", "3", "--json"] + args, check=True,
                                            capture_output=True, text=True).stdout)
            py = pdamp.sweep(path, points=3, set=sets)
            self.assertEqual([p["sigma_x"] for p in cli["points"]], list(py["sigma_x"]))
            self.assertEqual(cli["ratio"], py["ratio"])
            self.assertEqual(cli["reproduce"], py["reproduce"])

    def test_design_object(self):
        d = pdamp.load(DESIGN, set=["particles.count=2"], seed=7)
        self.assertEqual(d.name, "python-test")
        self.assertEqual(d.to_dict()["particles"]["count"], 2)
        self.assertEqual(d.to_dict()["simulation"]["seed"], 7)
        # mu = N rho pi d^3 / (6 M)
        mu = 2 * 7800 * math.pi * 0.0073**3 / (6 * 0.573)
        self.assertAlmostEqual(d.mass_ratio, mu, delta=1e-12 * mu)
        self.assertIn("steps_per_contact", d.resolved()["simulation"])

    def test_bad_designs_raise_value_error_naming_the_field(self):
        with self.assertRaisesRegex(ValueError, "particles.count"):
            pdamp.load(DESIGN, set=["particles.count=-1"])
        with self.assertRaisesRegex(ValueError, "partcles"):
            pdamp.load(design(), set=["partcles.count=1"])
        with self.assertRaisesRegex(ValueError, "no such design file"):
            pdamp.load("/nonexistent/design.json")
        with self.assertRaises(TypeError):
            pdamp.load({"structure": {1: 2}})
        with self.assertRaisesRegex(ValueError, "band"):
            pdamp.simulate(DESIGN, frequency=100.0)


class Physics(unittest.TestCase):
    def test_bare_structure_reads_its_closed_form(self):
        r = pdamp.simulate(design(particles={"count": 0}))
        # sigma_x0 = a |H| / sqrt(2), |H|^2 = (1 + (2 zeta r)^2) / ((1 - r^2)^2 + (2 zeta r)^2) at
        # r = f / fn: the base's amplitude a transmitted to the mass, as an r.m.s.
        rr = r["frequency_hz"] / 11.4
        q = (2 * 0.05 * rr)**2
        s0 = 1e-3 / math.sqrt(2) * math.sqrt((1 + q) / ((1 - rr**2)**2 + q))
        self.assertAlmostEqual(r["sigma_x0"], s0, delta=1e-9 * s0)
        # The 40-period window after a transient decayed by e^-6: the simulated response is the
        # closed form to within the integrator's error.
        self.assertAlmostEqual(r["sigma_x"], r["sigma_x0"], delta=0.01 * r["sigma_x0"])
        self.assertAlmostEqual(r["ratio"], 1.0, delta=0.01)
        self.assertEqual(r["impacts"]["total"], 0)
        # The energy ledger (base work = damping + stored change) closes to the integrator's error.
        self.assertLess(r["energy_balance_error"], 0.01)

    def test_sweep_returns_the_band_as_arrays(self):
        r = pdamp.sweep(design(particles={"count": 0}), points=4,
                        set=["simulation.periods=40", "simulation.replicates=1"])
        for key in ("frequency_hz", "sigma_x", "sigma_x_stderr", "sigma_x0", "eme"):
            self.assertIsInstance(r[key], np.ndarray, key)
            self.assertEqual(r[key].shape, (4,), key)
        f = r["frequency_hz"]
        self.assertAlmostEqual(f[0], 0.8 * 11.4, delta=1e-9)
        self.assertAlmostEqual(f[-1], 1.2 * 11.4, delta=1e-9)
        self.assertTrue(np.all(np.diff(f) > 0))
        np.testing.assert_allclose(r["sigma_x"], r["sigma_x0"], rtol=0.03)
        self.assertEqual([p["sigma_x"] for p in r["points"]], list(r["sigma_x"]))

    def test_optimize_finds_an_optimum_inside_the_bounds(self):
        r = pdamp.optimize(DESIGN, amplitude=False)
        self.assertTrue(r["found"])
        best = r["best"]
        self.assertEqual(best["count"], 2)
        self.assertGreaterEqual(best["length_x"], 0.012 - 1e-12)
        self.assertLessEqual(best["length_x"], 0.030 + 1e-12)
        self.assertGreater(best["ratio"], 0)
        self.assertLess(best["ratio"], 1.2)
        self.assertIsInstance(r["response_curve"]["sigma_x"], np.ndarray)
        self.assertEqual(len(r["response_curve"]["frequency_hz"]), len(r["response"]))

    def test_study_returns_its_columns(self):
        sets = ["search.peak.grid=3", "search.peak.max_points=1", "simulation.periods=30",
                "simulation.transient_periods=10", "simulation.replicates=1"]
        r = pdamp.study(DESIGN, ["contact.restitution=0.3,0.9"], set=sets)
        self.assertEqual(len(r["points"]), 2)
        np.testing.assert_array_equal(r["columns"]["contact.restitution"], [0.3, 0.9])
        self.assertTrue(np.all(r["columns"]["ratio"] > 0))
        # A study file that names the design (relative to itself) and the same fields: the same points.
        with tempfile.TemporaryDirectory() as tmp:
            with open(os.path.join(tmp, "design.json"), "w") as f:
                json.dump(DESIGN, f)
            study_file = os.path.join(tmp, "study.json")
            with open(study_file, "w") as f:
                json.dump({"design": "design.json", "set": sets, "vary": ["contact.restitution=0.3,0.9"]}, f)
            from_file = pdamp.study(study_file)
        np.testing.assert_array_equal(from_file["columns"]["ratio"], r["columns"]["ratio"])
        self.assertTrue(from_file["reproduce"].startswith("pdamp study " + study_file))


class Interrupt(unittest.TestCase):
    def test_ctrl_c_stops_a_long_run(self):
        # About 7 s on one core (3e7 steps); a run checks its stop flag every 1 % of its steps.
        long_run = design(simulation={"periods": 2000, "transient_periods": 10, "replicates": 1})
        timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
        start = time.monotonic()
        timer.start()
        try:
            with self.assertRaises(KeyboardInterrupt):
                pdamp.simulate(long_run, threads=1)
        finally:
            timer.cancel()
        self.assertLess(time.monotonic() - start, 2.5)
        # The module holds no state a stop leaves behind: the next run goes to the end.
        r = pdamp.simulate(design(particles={"count": 0}), set=["simulation.periods=30"])
        self.assertGreater(r["sigma_x"], 0)


if __name__ == "__main__":
    unittest.main()
