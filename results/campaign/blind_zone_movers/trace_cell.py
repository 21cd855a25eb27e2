"""Trace a published obstacle cell near (x, y): every step it is in /obstacle_cells, its track id
and velocity, the mover's true surface distance to it and the robot's distance to it.
Usage: trace_cell.py <world> <mover index> <x> <y> [t_from]"""
import sys, numpy as np
sys.path.insert(0, '/work/runs/mover_analysis')
import analyze
from dlgp_cbf_ros.sim.world import load_world
name, idx, x, y = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
t0 = float(sys.argv[5]) if len(sys.argv) > 5 else 0.0
w = load_world(f'/work/runs/c_round/round_static_325/worlds/{name}.yaml')
s = analyze.read_bag(f'/work/runs/mover_analysis/{name}/bag')
m = w.obstacles[idx]; prev = None
for t in sorted(s):
    if t < t0 or '/obstacle_cells' not in s[t]:
        continue
    oc = s[t]['/obstacle_cells']; st = s[t]['/sim/state']
    d = np.hypot(oc['x'] - x, oc['y'] - y); k = int(np.argmin(d))
    present = d[k] < 0.06
    state = (present, int(oc['track_id'][k]) if present else None)
    if state != prev:
        c = m.position_at(t)
        print(f"t={t:6.2f} present={present} tid={state[1]} v=({oc['vx'][k]:.2f},{oc['vy'][k]:.2f}) cell=({oc['x'][k]:.2f},{oc['y'][k]:.2f}) mover surf->cell {np.hypot(c[0]-x, c[1]-y)-m.bounding_radius:.2f} mover v={np.round(m.velocity_at(t),2)} robot->cell {np.hypot(float(st['x'])-x, float(st['y'])-y):.2f}")
        prev = state
