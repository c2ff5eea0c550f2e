#!/usr/bin/env python3
"""docs/design.schema.json against the page it is made from and against pdamp's reader: the
committed schema is the page's, every shipped design and every design `pdamp init` writes is
valid under it, and designs broken one key at a time are refused by both the schema and pdamp.

    schema_test.py PDAMP_BINARY SOURCE_DIR
"""
import copy
import json
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import jsonschema

PDAMP = sys.argv[1] if len(sys.argv) > 1 else "pdamp"
SOURCE = Path(sys.argv[2] if len(sys.argv) > 2 else ".")


def schema():
    return json.loads((SOURCE / "docs" / "design.schema.json").read_text())


def validator():
    s = schema()
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


def set_path(d, path, value):
    *parents, leaf = path.split(".")
    for p in parents:
        d = d.setdefault(p, {})
    if value is DELETE:
        del d[leaf]
    else:
        d[leaf] = value


DELETE = object()

# One key broken at a time in the quick start, each a different rule of the schema.
BROKEN = [
    ("unknown top-level key", "colour", "red"),
    ("unknown key in a section", "particles.cuont", 4),
    ("unknown key in a nested section", "search.peak.gird", 9),
    ("required key missing", "structure.mass", DELETE),
    ("required section missing", "contact", DELETE),
    ("negative count", "particles.count", -1),
    ("fractional count", "particles.count", 2.5),
    ("count as a string", "particles.count", "4"),
    ("zero mass", "structure.mass", 0),
    ("restitution above 1", "contact.restitution", 1.2),
    ("restitution 0 (open end)", "contact.restitution", 0),
    ("unknown shape", "container.shape", "sphere"),
    ("unknown integrator", "simulation.integrator", "euler"),
    ("settle budget below -1", "simulation.settle_periods", -2),
    ("band of one number", "excitation.band", [11.0]),
    ("band with a negative frequency", "excitation.band", [-1.0, 12.0]),
    ("replicates beyond the range", "simulation.replicates", 10001),
    ("boolean as a string", "simulation.free_flight", "yes"),
]


class Schema(unittest.TestCase):
    def test_the_committed_schema_is_the_pages(self):
        r = subprocess.run([sys.executable, str(SOURCE / "scripts" / "design-schema.py"), "--check"],
                           capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)

    def test_every_shipped_design_is_valid(self):
        v = validator()
        designs = sorted((SOURCE / "designs").glob("*.json"))
        self.assertGreaterEqual(len(designs), 6)
        for path in designs:
            errors = [e.message for e in v.iter_errors(json.loads(path.read_text()))]
            self.assertEqual(errors, [], path.name)

    def test_a_design_from_init_is_valid(self):
        v = validator()
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "floor.json"
            r = subprocess.run([PDAMP, "init", str(out), "--frequency", "5", "--mass", "200", "--damping",
                                "0.02", "--amplitude", "1e-3", "--mass-ratio", "0.02"],
                               capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertEqual([e.message for e in v.iter_errors(json.loads(out.read_text()))], [])

    def test_a_design_broken_one_key_at_a_time_is_refused_by_both(self):
        v = validator()
        base = json.loads((SOURCE / "designs" / "quickstart.json").read_text())
        # A run of two periods, should pdamp take a broken design.
        base["simulation"].update({"periods": 2, "transient_periods": 1, "settle_periods": 0})
        self.assertTrue(v.is_valid(base))
        with tempfile.TemporaryDirectory() as tmp:
            for what, path, value in BROKEN:
                with self.subTest(what):
                    d = copy.deepcopy(base)
                    set_path(d, path, value)
                    self.assertFalse(v.is_valid(d), f"the schema accepts: {what}")
                    f = Path(tmp) / "broken.json"
                    f.write_text(json.dumps(d))
                    # optimize is the command that reads the search section.
                    cmd = "optimize" if path.startswith("search") else "simulate"
                    r = subprocess.run([PDAMP, cmd, str(f), "--threads", "1"], capture_output=True, text=True,
                                       timeout=60)
                    self.assertEqual(r.returncode, 2, f"pdamp accepts: {what}\n{r.stdout}{r.stderr}")
                    self.assertIn("broken.json", r.stderr)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1])
