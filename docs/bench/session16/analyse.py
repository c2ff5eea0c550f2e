#!/usr/bin/env python3
# Session 16's numbers from its fig9-200 evaluations (docs/benchmarks.md, "Session 16"): the
# error per evaluation, where R was read, what the reference's parabola predicts from those
# frequencies, and how the screening samples and the vertex correlate over the evaluations.
# Run from the repository root: python3 docs/bench/session16/analyse.py
import glob, json, math, statistics as st

R_REF = json.load(open('bench/reference/fig9-200.json'))['ratio']
# The weighted parabola through the reference's five points (sessions 14-15): top, value, curvature.
TOP_F, TOP_MM, CURV_MM = 9.781, 5.851, 0.038  # curvature per (0.05 Hz)^2
REF_980_MM = 5.8404  # the 9.80 Hz point, R_ref's


def parabola(f):
    return TOP_MM - CURV_MM * ((f - TOP_F) / 0.05) ** 2


def corr(a, b):
    ma, mb = st.mean(a), st.mean(b)
    return sum((x - ma) * (y - mb) for x, y in zip(a, b)) / ((len(a) - 1) * st.stdev(a) * st.stdev(b))


evals = []
for path in sorted(glob.glob('docs/bench/session16/fig9-default-*.json')):
    evals.append(json.load(open(path))['scenes'][0]['rows'][0]['evaluations'][0])
err = [e['ratio'] / R_REF - 1 for e in evals]
at = [e['peak_frequency_hz'] for e in evals]
print(f'{len(evals)} evaluations: R error {100 * st.mean(err):+.2f} % (sd {100 * st.stdev(err):.2f} %, '
      f'se {100 * st.stdev(err) / math.sqrt(len(err)):.2f} %)')
print(f'read at {st.mean(at):.4f} Hz, sd {st.stdev(at):.4f} Hz ({min(at):.3f}-{max(at):.3f})')
pred = st.mean(parabola(f) for f in at)
print(f'the parabola predicts {100 * (pred / REF_980_MM - 1):+.2f} % against the 9.80 Hz point, '
      f'{100 * (pred / TOP_MM - 1):+.2f} % against its top')
print(f'CPU s an evaluation {st.mean(e["cpu_seconds"] for e in evals):.0f}, runs {st.mean(e["runs"] for e in evals):.1f}')
vertex, centre, flanks = [], [], []
for e in evals:
    six = [p for p in e['samples'] if p['replicates'] == 6]
    c = max(six, key=lambda p: p['sigma_x'])
    vertex.append(next(p['sigma_x'] for p in e['samples'] if abs(p['frequency_hz'] - e['peak_frequency_hz']) < 1e-9))
    centre.append(c['sigma_x'])
    flanks.append(st.mean(p['sigma_x'] for p in six if p is not c))
print(f'correlation over evaluations: vertex-centre {corr(vertex, centre):+.2f}, centre-flanks {corr(centre, flanks):+.2f}; '
      f'centre mean {1e3 * st.mean(centre):.3f} mm')
