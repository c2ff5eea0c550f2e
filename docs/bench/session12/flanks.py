import json,sys
# For each evaluation read at a vertex: the flanks of the top three (the vertex excluded) at the
# moment it was read, relative to the centre. >= 0.85 on both: the session-12 rule reads the same.
for fn in sys.argv[1:]:
  d=json.load(open(fn))
  for sc in d['scenes']:
    for row in sc['rows']:
      for e in row.get('evaluations',[]):
        S=sorted(e['samples'],key=lambda s:s['frequency_hz'])
        v=e['peak_frequency_hz']
        rest=[s for s in S if abs(s['frequency_hz']-v)>1e-9]
        i=max(range(len(rest)),key=lambda k:rest[k]['sigma_x'])
        L,C,R=rest[i-1],rest[i],rest[i+1]
        lo=min(L['sigma_x'],R['sigma_x'])/C['sigma_x']
        print(f"{fn.split('/')[-1]} {sc['scene']} {row['solver']} seed {e['seed']}: vertex {v:.4f}, top three {L['frequency_hz']:.3f} {C['frequency_hz']:.3f} {R['frequency_hz']:.3f}, lower flank {lo:.3f} {'same' if lo>=0.85 else 'DIFFERS'}")
