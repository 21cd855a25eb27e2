"""Summary table over the analysed worlds (reads <world>/summary.json, <world>/timeline.csv).
Usage: make_table.py <world> ... > table.md"""
import csv, json, math, sys
from pathlib import Path
HERE = Path('/work/runs/mover_analysis')
CLASS = json.loads((HERE / 'classes.json').read_text())

def fl(x):
    return None if x in ('', None) else float(x)

def f(x, nd=2):
    return '-' if x is None else f'{x:.{nd}f}'

print('| world | contact t (same as campaign) | mover r, speed | robot->contact / mover->robot / closing m/s | blind entry before contact s | last scan hit, track last measured (rel. s) | true turn (rel. s) | est. speed (true), dir err at last good measurement | coasting est. speed, dir err, pos err at -1 s | track pos err at contact m | nearest believed mover cell / static cell on mover vs true surface, from centre at contact m | steps with a lead/stop row on the mover track (on a static cell on the mover), last 1 s | lead-row h on mover (true) at contact | relaxed steps last 3 s | robot v last 2 s mean (min..max), yaw change deg | class |')
print('|' + '---|' * 17)
for w in sys.argv[1:]:
    s = json.loads((HERE / w / 'summary.json').read_text())
    tl = list(csv.DictReader(open(HERE / w / 'timeline.csv')))
    tc = s['contact_time']
    before = [r for r in tl if float(r['t']) <= tc + 1e-6]
    good = [r for r in before if r['trk_present'] == 'True' and fl(r['trk_unseen']) == 0.0
            and fl(r['trk_pos_err']) < s['mover_radius'] + 0.2]
    g = good[-1] if good else None
    last_meas = None if g is None else float(g['t']) - tc
    # if the last good measurement is older than the timeline window, take it from the summary
    turns = [t - tc for t, d in s['mover_motion_changes_last6s']]
    last = before[-1]
    last1 = [r for r in before if float(r['t']) >= tc - 1.0 - 1e-6]
    l2 = [r for r in before if float(r['t']) >= tc - 2.0 - 1e-6]
    v = [float(r['v']) for r in l2]
    yaw = [float(r['yaw_deg']) for r in l2]
    dyaw = (yaw[-1] - yaw[0] + 180) % 360 - 180
    ids = s['measuring_track_ids']
    lm = f(last_meas, 1) if last_meas is not None else (f(ids[-1][2] - tc, 1) + '*' if ids else 'never')
    est = '-' if g is None else f"{float(g['trk_speed']):.2f} ({float(g['mover_speed']):.2f}), {f(fl(g['trk_dir_err']), 0)}"
    m1 = s['track_at_contact_minus_1']
    co = '-' if not m1['trk_present'] else f"{m1['trk_speed']:.2f}, {f(m1['trk_dir_err'], 0)}, {m1['trk_pos_err']:.2f}"
    print(f"| {w} | {tc:.2f} ({'yes' if s['same_contact'] else 'NO'}) | {s['mover_radius']:.2f}, {s['mover_speed']:.2f} | "
          f"{s['robot_speed_toward_contact']:.2f} / {s['mover_speed_toward_robot']:.2f} / {s['closing_speed']:.2f} | "
          f"{f(s['blind_entry_before_contact'], 1)} | {f(None if s['last_scan_hit'] is None else s['last_scan_hit'] - tc, 1)}, {lm} | "
          f"{', '.join(f'{t:+.1f}' for t in turns) or 'none'} | {est} | {co} | {f(fl(last['trk_pos_err']))} | "
          f"{f(fl(last['trk_cells_min_d']))} / {f(fl(last['static_cells_on_true_min_d']))} vs {float(last['d_surf']):.2f} | "
          f"{sum(int(r['mrows_track'] or 0) > 0 for r in last1)} (static cell on mover: {sum(int(r['mrows_static'] or 0) > 0 for r in last1)}) / {len(last1)} | "
          f"{f(fl(last['mrow_h']))} ({f(fl(last['mrow_true_h']))}) | {s['last3s_relaxed_steps']} / {s['last3s_steps']} | "
          f"{sum(v)/len(v):.2f} ({min(v):.2f}..{max(v):.2f}), {dyaw:.0f} | {CLASS.get(w, '?')} |")
