"""Tracks and cells near the contacted mover at given times.
Usage: tracks_near.py <world> <mover index> <t> [<t> ...]"""
import sys, numpy as np
sys.path.insert(0, '/work/runs/mover_analysis')
import analyze
from dlgp_cbf_ros.sim.world import load_world
name, idx = sys.argv[1], int(sys.argv[2])
w = load_world(f'/work/runs/c_round/round_static_325/worlds/{name}.yaml')
s = analyze.read_bag(f'/work/runs/mover_analysis/{name}/bag')
m = w.obstacles[idx]
for tt in map(float, sys.argv[3:]):
    t = min(s, key=lambda k: abs(k - tt)); st = s[t]['/sim/state']
    p = np.array([float(st['x']), float(st['y'])]); c = m.position_at(t); snap = w.snapshot(t)
    print(f't={t} robot {np.round(p,2)} mover {np.round(c,2)} v {np.round(m.velocity_at(t),2)} d_surf {np.hypot(*(c-p))-m.bounding_radius:.2f}')
    tr = s[t]['/tracked_obstacles']
    for r in tr:
        dc = np.hypot(r['x'] - c[0], r['y'] - c[1])
        if dc < 1.2:
            sd = snap.surface_distances(np.array([r['x'], r['y']]))
            print(f"   track {r['id']} at ({r['x']:.2f},{r['y']:.2f}) a={r['a']:.2f} b={r['b']:.2f} v=({r['vx']:.2f},{r['vy']:.2f}) unseen={r['unseen_time']:.1f} dist to mover centre {dc:.2f}; inside/nearest true: {w.obstacles[int(np.argmin(sd))].name} {sd.min():.2f}")
    oc = s[t]['/obstacle_cells']; cp = np.stack([oc['x'], oc['y']], 1).astype(float)
    dd = snap.surface_distances_many(cp)[:, idx]; sel = dd < 0.15
    print('   cells on mover surface: ids', sorted(set(oc['track_id'][sel].tolist())), 'n', int(sel.sum()))
