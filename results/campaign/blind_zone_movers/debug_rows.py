"""Debug: the min-h row's cell at a few steps before contact (position, id, velocity, distance to
each true obstacle surface). Usage: debug_rows.py <world> <t> [<t> ...]"""
import sys, json, csv, numpy as np
sys.path.insert(0, '/work/runs/mover_analysis')
import analyze
from dlgp_cbf_ros.sim.world import load_world
name = sys.argv[1]
w = load_world(f'/work/runs/c_round/round_static_325/worlds/{name}.yaml')
s = analyze.read_bag(f'/work/runs/mover_analysis/{name}/bag')
for tt in map(float, sys.argv[2:]):
    t = min(s, key=lambda k: abs(k - tt)); st = s[t]['/sim/state']
    p = np.array([float(st['x']), float(st['y'])]); br = s[t]['/barrier/constraint']; oc = s[t]['/obstacle_cells']
    snap = w.snapshot(t); cp = np.stack([oc['x'], oc['y']], 1).astype(float)
    print(f't={t} robot {np.round(p,2)} yaw {float(st["yaw"]):.2f}')
    for j in np.argsort(br['h']):
        q = np.array([br['x'][j], br['y'][j]]); g = np.array([br['grad_x'][j], br['grad_y'][j]])
        imp = q - (br['h'][j] + analyze.H0) * g / max(np.hypot(*g), 1e-9)
        kc = int(np.argmin(np.hypot(*(cp - imp).T)))
        dd = snap.surface_distances(cp[kc])
        o = np.argsort(np.abs(dd))[:2]
        print(f'  h={br["h"][j]:.3f} dhdt={br["dh_dt"][j]:.3f} q={np.round(q,2)} implied={np.round(imp,2)} cell={np.round(cp[kc],2)} (imp-cell {np.hypot(*(imp-cp[kc])):.2f}) tid={oc["track_id"][kc]} v=({oc["vx"][kc]:.2f},{oc["vy"][kc]:.2f}) nearest true: ' + ', '.join(f'{w.obstacles[i].name} {dd[i]:.2f}' for i in o))
