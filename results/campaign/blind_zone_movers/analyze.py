"""What perception and the barrier knew about the contacted mover before first contact.

Usage: PYTHONPATH=/work/main /work/main/.venv/bin/python analyze.py <world> [<world> ...]

Reads /work/runs/mover_analysis/<world>/{metrics.json,trajectory.csv,bag}, the campaign's world
yaml and metrics.json. Writes <world>/timeline.csv (every step of the last 5 s),
<world>/summary.json, <world>/section.md and summaries.json.

Definitions
- truth: world.obstacles[i].position_at / velocity_at (dlgp_cbf_ros/sim/world.py); robot pose
  from /sim/state (the simulator's true state; no odometry faults in these worlds).
- d_surf: horizontal distance sensor (= robot centre) -> mover's true surface. Blind-zone entry:
  the last step before contact at which d_surf went below sensor.range_min.
- scan hits: /scan endpoints within 3 cm of the mover's true surface (and nearer to it than to
  any other obstacle); cells: distinct 0.1 m odom cells of those endpoints.
- mover track: the id of the measured (unseen_time 0) /tracked_obstacles entry whose centre is
  nearest to the mover's true centre (within r + 0.2 m) at the last such step before contact;
  this id is then followed over the whole window.
- barrier rows (/barrier/constraint): kind from the row point (leading point p + L e, robot
  centre = body row, else stop row). The row's cell: the published /obstacle_cells point nearest
  to q - (h + footprint + margin) grad/|grad| (h is a distance in metres). A row is "on the
  mover track" if that cell carries the mover track's id; "true h" of the mover at a row point
  is |q - c| - r - footprint - margin.
"""
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from dlgp_cbf_ros.bag import TYPESTORE
from dlgp_cbf_ros.sim.world import load_world

HERE = Path('/work/runs/mover_analysis')
CAMPAIGN = Path('/work/runs/c_round/round_static_325')
FOOT = 0.124          # footprint radius (params.yaml)
MARGIN = 0.1          # barrier safety_margin (config/barrier_dlgp_cbf_plus.yaml)
LP = 0.1              # leading_point_distance (config/common.yaml)
H0 = FOOT + MARGIN
DTYPES = {5: 'i4', 7: 'f4', 8: 'f8'}
TOPICS = ('/sim/state', '/scan', '/tracked_obstacles', '/obstacle_cells', '/barrier/constraint',
          '/controller/status')


def cloud(msg):
    dtype = np.dtype({'names': [f.name for f in msg.fields],
                      'formats': [DTYPES[f.datatype] for f in msg.fields],
                      'offsets': [f.offset for f in msg.fields], 'itemsize': msg.point_step})
    n = msg.width * msg.height
    return np.frombuffer(bytes(msg.data[:n * msg.point_step]), dtype=dtype, count=n)


def read_bag(path):
    steps = {}
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        for conn, t_ns, data in reader.messages(connections=conns):
            msg = TYPESTORE.deserialize_cdr(data, conn.msgtype)
            slot = steps.setdefault(round(t_ns * 1e-9, 2), {})
            if conn.msgtype.endswith('PointCloud2'):
                slot[conn.topic] = cloud(msg)
            elif conn.msgtype.endswith('DiagnosticStatus'):
                slot[conn.topic] = {kv.key: kv.value for kv in msg.values}
            elif conn.topic == '/scan':
                slot[conn.topic] = (np.asarray(msg.ranges, dtype=float), msg.angle_min,
                                    msg.angle_increment)
    return steps


def angle_deg(a, b):
    na, nb = np.hypot(*a), np.hypot(*b)
    if na < 1e-6 or nb < 1e-6:
        return None
    return math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(a, b)) / (na * nb)))))


def wrap(a):
    return (a + 180.0) % 360.0 - 180.0


def f(x, nd=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '-'
    return f'{x:.{nd}f}'


def analyse(name):
    out = HERE / name
    world = load_world(CAMPAIGN / 'worlds' / f'{name}.yaml')
    mine = json.loads((out / 'metrics.json').read_text())
    theirs = json.loads((CAMPAIGN / 'runs' / name / 'dlgp_cbf_plus' / 'metrics.json').read_text())
    rows = list(csv.DictReader(open(out / 'trajectory.csv')))
    contact = next(r for r in rows if r['contact_time'])
    t_c = float(contact['contact_time'])
    index = [o.name for o in world.obstacles].index(contact['contact_obstacle'])
    mover = world.obstacles[index]
    r_m = mover.bounding_radius
    rm = world.sensor.range_min

    cpt = np.array([float(contact['contact_x']), float(contact['contact_y'])])
    rpos = np.array([float(contact['contact_robot_x']), float(contact['contact_robot_y'])])
    rvel = np.array([float(contact['contact_robot_vx']), float(contact['contact_robot_vy'])])
    ovel = np.array([float(contact['contact_obstacle_vx']), float(contact['contact_obstacle_vy'])])
    n = (cpt - rpos) / np.linalg.norm(cpt - rpos)
    closing = float(np.dot(rvel - ovel, n))

    steps = read_bag(out / 'bag')
    times = [t for t in sorted(steps) if '/sim/state' in steps[t] and t <= t_c + 0.1 + 1e-6]
    tl = []
    for t in times:
        s = steps[t]
        st = s['/sim/state']
        x, y, yaw, v, w = (float(st[k]) for k in ('x', 'y', 'yaw', 'v', 'w'))
        p = np.array([x, y])
        c = mover.position_at(t)
        vel = mover.velocity_at(t)
        snap = world.snapshot(t)
        lead = p + LP * np.array([math.cos(yaw), math.sin(yaw)])
        r = dict(t=t, x=x, y=y, yaw_deg=math.degrees(yaw), v=v, w=w,
                 mover_x=c[0], mover_y=c[1], mover_vx=vel[0], mover_vy=vel[1],
                 mover_speed=float(np.hypot(*vel)),
                 mover_heading_deg=math.degrees(math.atan2(vel[1], vel[0])),
                 d_surf=float(np.hypot(*(c - p)) - r_m),
                 true_h_body=float(np.hypot(*(c - p)) - r_m - H0),
                 true_h_lead=float(np.hypot(*(c - lead)) - r_m - H0),
                 bearing_deg=wrap(math.degrees(math.atan2(c[1] - p[1], c[0] - p[0]) - yaw)))
        # Scan returns on the mover.
        r['scan_hits'] = r['scan_cells'] = 0
        if '/scan' in s:
            ranges, amin, ainc = s['/scan']
            ang = amin + ainc * np.arange(len(ranges)) + yaw
            ok = np.isfinite(ranges)
            pts = p + ranges[ok, None] * np.stack([np.cos(ang[ok]), np.sin(ang[ok])], 1)
            if len(pts):
                dist = snap.surface_distances_many(pts)
                on = (np.abs(dist[:, index]) < 0.03) & (np.argmin(np.abs(dist), 1) == index)
                r['scan_hits'] = int(on.sum())
                r['scan_cells'] = len({(math.floor(a / 0.1), math.floor(b / 0.1)) for a, b in pts[on]})
        r['_p'], r['_lead'], r['_c'], r['_vel'], r['_snap'] = p, lead, c, vel, snap
        r['_tr'] = s.get('/tracked_obstacles')
        r['_oc'] = s.get('/obstacle_cells')
        r['_br'] = s.get('/barrier/constraint')
        cs = s.get('/controller/status') or {}
        r.update(ctrl_status=cs.get('status'), ctrl_reason=cs.get('reason'),
                 ctrl_h=float(cs.get('h', 'nan')), ctrl_dh_dt=float(cs.get('dh_dt', 'nan')),
                 ctrl_slack=float(cs.get('slack', 'nan')),
                 cmd_v=float(cs.get('v', 'nan')), cmd_w=float(cs.get('w', 'nan')))
        # Measured track nearest to the true centre.
        r['near_tid'] = None
        tr = r['_tr']
        if tr is not None and len(tr):
            dc = np.hypot(tr['x'] - c[0], tr['y'] - c[1])
            k = int(np.argmin(dc))
            if dc[k] < r_m + 0.2 and tr['unseen_time'][k] == 0.0:
                r['near_tid'] = int(tr['id'][k])
        tl.append(r)

    before = [r for r in tl if r['t'] <= t_c + 1e-6]
    measured = [r for r in before if r['near_tid'] is not None]
    tid = measured[-1]['near_tid'] if measured else None
    # Track ids that measured the mover over the episode (id switches).
    ids_seq = []
    for r in measured:
        if not ids_seq or ids_seq[-1][0] != r['near_tid']:
            ids_seq.append([r['near_tid'], r['t'], r['t']])
        ids_seq[-1][2] = r['t']

    for r in tl:
        c, vel, p, snap = r['_c'], r['_vel'], r['_p'], r['_snap']
        tr, oc, br = r['_tr'], r['_oc'], r['_br']
        r.update(trk_present=False, trk_unseen=None, trk_pos_err=None, trk_speed=None,
                 trk_speed_err=None, trk_dir_err=None, trk_vec_err=None, trk_a=None,
                 trk_cells=0, trk_cells_min_d=None, trk_cells_on_true=0)
        if tid is not None and tr is not None and len(tr) and (tr['id'] == tid).any():
            k = int(np.flatnonzero(tr['id'] == tid)[0])
            tv = np.array([tr['vx'][k], tr['vy'][k]], dtype=float)
            r.update(trk_present=True, trk_unseen=float(tr['unseen_time'][k]),
                     trk_pos_err=float(np.hypot(tr['x'][k] - c[0], tr['y'][k] - c[1])),
                     trk_speed=float(np.hypot(*tv)),
                     trk_speed_err=float(np.hypot(*tv) - np.hypot(*vel)),
                     trk_dir_err=angle_deg(tv, vel), trk_vec_err=float(np.hypot(*(tv - vel))),
                     trk_a=float(tr['a'][k]))
        cp = None
        if oc is not None and len(oc):
            cp = np.stack([oc['x'], oc['y']], 1).astype(float)
            dd = snap.surface_distances_many(cp)
            dr = np.hypot(cp[:, 0] - p[0], cp[:, 1] - p[1])
            onm = (dd[:, index] < 0.15) & (np.argmin(dd, 1) == index)
            r['cells_on_true'] = int(onm.sum())
            r['cells_on_true_min_d'] = float(dr[onm].min()) if onm.any() else None
            ghost = onm & (oc['track_id'] < 0)
            r['static_cells_on_true'] = int(ghost.sum())
            r['static_cells_on_true_min_d'] = float(dr[ghost].min()) if ghost.any() else None
            r['_ghost_xy'] = cp[ghost]
            if tid is not None:
                mt = oc['track_id'] == tid
                r['trk_cells'] = int(mt.sum())
                if mt.any():
                    r['trk_cells_min_d'] = float(dr[mt].min())
                    r['trk_cells_on_true'] = int((mt & onm).sum())
        else:
            r['cells_on_true'] = 0
            r['cells_on_true_min_d'] = None
        r.update(n_rows=0, hmin=None, hmin_kind=None, hmin_src=None, hmin_dhdt=None,
                 mrows=0, mrows_track=0, mrows_static=0, mrow_h=None, mrow_dhdt=None, mrow_kind=None, mrow_true_h=None,
                 mrow_grad_angle=None)
        if br is not None and len(br):
            r['n_rows'] = len(br)
            info = []
            # Every row carries the leading point as x, y; the message is [lead K][body K][stop K]
            # (barrier_node._evaluate, stacked_rows). Body rows: h(p) + margin with the gradient
            # projected on the heading; stop rows: evaluated at the braking stop point.
            K = len(br) // 3 if len(br) % 3 == 0 else len(br)
            e = np.array([math.cos(math.radians(r['yaw_deg'])), math.sin(math.radians(r['yaw_deg']))])
            for j in range(len(br)):
                kind = ('lead', 'body', 'stop')[min(j // K, 2)]
                q = np.array([br['x'][j], br['y'][j]], dtype=float)
                if kind == 'stop':
                    q = q + r['v'] * abs(r['v']) / 2.0 * e  # stop_deceleration 1.0 (params.yaml)
                elif kind == 'body':
                    q = p
                g = np.array([br['grad_x'][j], br['grad_y'][j]], dtype=float)
                src, cell_tid = None, None
                r.setdefault(f'hmin_{kind}', float(br['h'][j]))
                r[f'hmin_{kind}'] = min(r[f'hmin_{kind}'], float(br['h'][j]))
                if kind != 'body' and np.hypot(*g) > 1e-3 and cp is not None:
                    implied = q - (br['h'][j] + H0) * g / np.hypot(*g)
                    kc = int(np.argmin(np.hypot(cp[:, 0] - implied[0], cp[:, 1] - implied[1])))
                    cell_tid = int(oc['track_id'][kc])
                    true_o = int(np.argmin(np.abs(dd[kc])))
                    src = ('MOVER-TRACK' if tid is not None and cell_tid == tid else
                           f'track{cell_tid}' if cell_tid >= 0 else f'static:{world.obstacles[true_o].name}')
                    if cell_tid < 0 and true_o == index:
                        src = 'static-cell-on-MOVER'
                true_h = float(np.hypot(*(c - q)) - r_m - H0) + (MARGIN if kind == 'body' else 0.0)
                # Angle between the row's gradient and the direction mover -> row point.
                ga = angle_deg(g, q - c)
                info.append((float(br['h'][j]), kind, src, float(br['dh_dt'][j]), true_h, ga))
            j = min(range(len(info)), key=lambda j: info[j][0])
            r.update(hmin=info[j][0], hmin_kind=info[j][1], hmin_src=info[j][2],
                     hmin_dhdt=info[j][3])
            sel = [i for i in info if i[2] in ('MOVER-TRACK', 'static-cell-on-MOVER')]
            r['mrows'] = len(sel)
            r['mrows_track'] = sum(i[2] == 'MOVER-TRACK' for i in info)
            r['mrows_static'] = sum(i[2] == 'static-cell-on-MOVER' for i in info)
            if sel:
                b = min(sel, key=lambda i: i[0])
                r.update(mrow_h=b[0], mrow_kind=b[1], mrow_dhdt=b[3], mrow_true_h=b[4],
                         mrow_grad_angle=b[5])
        if r['trk_present']:
            k = int(np.flatnonzero(tr['id'] == tid)[0])
            tc = np.array([tr['x'][k], tr['y'][k]], dtype=float)
            sd = snap.surface_distances(tc)
            r['trk_nearest_true'] = world.obstacles[int(np.argmin(sd))].name
        for k in [k for k in r if k.startswith('_') and k != '_ghost_xy']:
            del r[k]

    # Events.
    entry = None
    for a, b in zip(before, before[1:]):
        if a['d_surf'] >= rm > b['d_surf']:
            entry = b['t']
    if entry is None and before and before[0]['d_surf'] < rm:
        entry = before[0]['t']
    seen = [r['t'] for r in before if r['scan_hits'] > 0]
    seen4 = [r['t'] for r in before if r['scan_cells'] >= 4]
    turns = []
    for a, b in zip(before, before[1:]):
        da = angle_deg((a['mover_vx'], a['mover_vy']), (b['mover_vx'], b['mover_vy']))
        if (da is not None and da > 10) or abs(a['mover_speed'] - b['mover_speed']) > 0.02:
            turns.append((b['t'], da))
    first_trk = next((r['t'] for r in before if r['trk_present']), None)
    moving_trk = next((r['t'] for r in before if r['trk_present'] and r['trk_speed'] > 0.02), None)

    def at(t):
        return min(tl, key=lambda r: abs(r['t'] - t))

    # Followed track: last step present, and a hijack (a measurement while hidden, far from the
    # mover: unseen_time back to 0 with position error > r + 0.2 m after the blind-zone entry).
    pres = [r for r in before if r['trk_present']]
    trk_last = pres[-1]['t'] if pres else None
    hijack = next((r for r in before if entry is not None and r['t'] > entry and r['trk_present']
                   and r['trk_unseen'] == 0.0 and r['trk_pos_err'] > r_m + 0.2), None)
    # Static (track_id -1) cells on the mover's true surface at contact: since when static?
    ghost_since = None
    last = before[-1]
    if len(last['_ghost_xy']):
        g0 = last['_ghost_xy'][np.argmin(np.hypot(*(last['_ghost_xy'] - np.array([last['x'], last['y']])).T))]
        # walk back through the bag's static cells for the same cell
        for t in reversed([r['t'] for r in before]):
            oc = steps[t].get('/obstacle_cells')
            if oc is None or not len(oc):
                break
            d = np.hypot(oc['x'] - g0[0], oc['y'] - g0[1])
            k = int(np.argmin(d))
            if d[k] > 0.06 or oc['track_id'][k] >= 0:
                break
            ghost_since = t
        ghost_info = dict(cell=[round(float(g0[0]), 2), round(float(g0[1]), 2)], static_since=ghost_since,
                          mover_surface_to_cell_then=float(np.hypot(*(mover.position_at(ghost_since) - g0)) - r_m),
                          robot_to_cell_then=float(np.hypot(at(ghost_since)['x'] - g0[0], at(ghost_since)['y'] - g0[1])))
    else:
        ghost_info = None
    for r in tl:
        r.pop('_ghost_xy', None)

    def track_state(t):
        r = at(t)
        return {k: r[k] for k in ('t', 'trk_present', 'trk_unseen', 'trk_pos_err', 'trk_speed',
                                  'mover_speed', 'trk_speed_err', 'trk_dir_err', 'trk_vec_err')}

    last1 = [r for r in before if r['t'] >= t_c - 1.0 - 1e-6]
    last2 = [r for r in before if r['t'] >= t_c - 2.0 - 1e-6]
    last3 = [r for r in before if r['t'] >= t_c - 3.0 - 1e-6]
    summary = dict(
        world=name, range_min=rm, contact_time=t_c, campaign_contact_time=theirs['contact_time_s'],
        same_contact=(abs(t_c - theirs['contact_time_s']) < 1e-9
                      and mine['contact_obstacle'] == theirs['contact_obstacle']),
        mover=mover.name, mover_radius=r_m, mover_speed=float(np.hypot(*ovel)),
        mover_heading_deg=math.degrees(math.atan2(ovel[1], ovel[0])),
        robot_heading_at_contact_deg=at(t_c)['yaw_deg'],
        contact_bearing_deg=wrap(math.degrees(math.atan2(n[1], n[0])) - at(t_c)['yaw_deg']),
        robot_speed_toward_contact=float(contact['contact_approach_speed']),
        mover_speed_toward_robot=float(-np.dot(ovel, n)), closing_speed=closing,
        blind_entry=entry, blind_entry_before_contact=None if entry is None else round(t_c - entry, 2),
        first_scan_hit=seen[0] if seen else None, last_scan_hit=seen[-1] if seen else None,
        last_scan_4cells=seen4[-1] if seen4 else None,
        mover_track_id=tid, measuring_track_ids=ids_seq,
        track_first=first_trk, track_first_moving=moving_trk,
        track_last_present=trk_last, track_hijack=None if hijack is None else dict(
            t=hijack['t'], pos_err=hijack['trk_pos_err'], nearest_true=hijack.get('trk_nearest_true')),
        static_cell_on_mover_at_contact=ghost_info,
        believed_mover_clearance_at_contact=at(t_c)['trk_cells_min_d'],
        static_cells_on_mover_min_d_at_contact=at(t_c)['static_cells_on_true_min_d'],
        true_mover_surface_dist_at_contact=at(t_c)['d_surf'],
        mover_motion_changes_last6s=[(t, d) for t, d in turns if t >= t_c - 6.0],
        track_at_entry_minus_0_5=track_state(entry - 0.5) if entry is not None else None,
        track_at_entry=track_state(entry) if entry is not None else None,
        track_at_contact_minus_1=track_state(t_c - 1.0),
        track_at_contact=track_state(t_c),
        last1s_rows_on_mover=sum(r['mrows'] > 0 for r in last1), last1s_steps=len(last1),
        last1s_hmin_src=sorted({str(r['hmin_src']) for r in last1}),
        last1s_mover_row_h=[r['mrow_h'] for r in last1],
        last1s_mover_true_h_lead=[round(r['true_h_lead'], 3) for r in last1],
        last1s_mover_true_h_body=[round(r['true_h_body'], 3) for r in last1],
        last3s_status=sorted({f"{r['ctrl_status']}: {r['ctrl_reason']}" for r in last3}),
        last3s_relaxed_steps=sum(r['ctrl_status'] == 'relaxed' for r in last3),
        last3s_steps=len(last3),
        last2s_v=[round(r['v'], 2) for r in last2], last2s_w=[round(r['w'], 2) for r in last2],
        last2s_yaw_deg=[round(r['yaw_deg'], 1) for r in last2],
        last2s_bearing_deg=[round(r['bearing_deg'], 0) for r in last2],
    )
    with open(out / 'timeline.csv', 'w', newline='') as fh:
        keys = list(tl[0].keys())
        for r in tl:
            keys += [k for k in r if k not in keys]
        wr = csv.DictWriter(fh, fieldnames=keys)
        wr.writeheader()
        for r in tl:
            wr.writerow(r)
    (out / 'summary.json').write_text(json.dumps(summary, indent=1))

    s_ = summary
    lines = [f'### {name}', '',
             f"- contact {t_c:.2f} s (campaign {theirs['contact_time_s']:.2f} s: "
             f"{'identical' if s_['same_contact'] else 'DIFFERENT'}), {mover.name} r = {r_m:.3f} m, "
             f"true {s_['mover_speed']:.3f} m/s heading {s_['mover_heading_deg']:.0f} deg; robot heading "
             f"{s_['robot_heading_at_contact_deg']:.0f} deg, contact bearing {s_['contact_bearing_deg']:.0f} deg; "
             f"robot toward contact {s_['robot_speed_toward_contact']:.2f} m/s, mover toward robot "
             f"{s_['mover_speed_toward_robot']:.2f} m/s, closing {closing:.2f} m/s",
             f"- mover motion changes (true) in the last 6 s: "
             + (', '.join(f"t = {t:.1f} s ({t - t_c:+.1f}, turn {f(d, 0)} deg)" for t, d in s_['mover_motion_changes_last6s']) or 'none'),
             f"- blind zone (surface < {rm} m) from {f(entry)} s = {f(s_['blind_entry_before_contact'])} s "
             f"before contact; last scan hit {f(s_['last_scan_hit'])} s, last scan with >= 4 cells "
             f"{f(s_['last_scan_4cells'])} s",
             f"- track measuring the mover: ids {[(i, round(a, 1), round(b, 1)) for i, a, b in ids_seq][-3:]} "
             f"(id, first, last measured); followed id {tid}: first published {f(first_trk)} s, "
             f"reported moving from {f(moving_trk)} s",
             f"- followed track last published {f(trk_last)} s ({f(None if trk_last is None else trk_last - t_c)} s); "
             f"hijack: {s_['track_hijack']}; static cell on the mover at contact: {ghost_info}",
             f"- controller, last 3 s: relaxed {s_['last3s_relaxed_steps']} / {s_['last3s_steps']} steps; "
             f"statuses {s_['last3s_status']}", '',
             '| t-tc | d_surf | bearing | scan hits/cells | track: unseen, pos err | est speed (true) | dir err deg | track cells, nearest to robot | rows on mover: h (true h), dh/dt, kind | min-h row: h, source, kind | min h lead/body/stop | ctrl | v, w |',
             '|' + '---|' * 13]
    done = set()
    for d in (3.0, 2.5, 2.0, 1.5, 1.2, 1.0, 0.8, 0.6, 0.4, 0.3, 0.2, 0.1, 0.0):
        r = at(t_c - d)
        if r['t'] in done:
            continue
        done.add(r['t'])
        trk = '-' if not r['trk_present'] else f"{r['trk_unseen']:.1f}, {r['trk_pos_err']:.2f}"
        est = '-' if not r['trk_present'] else f"{r['trk_speed']:.2f} ({r['mover_speed']:.2f})"
        mrow = ('-' if not r['mrows'] else
                f"{r['mrow_h']:.2f} ({r['mrow_true_h']:.2f}), {r['mrow_dhdt']:.2f}, {r['mrow_kind']}")
        reason = r['ctrl_reason'] or ''
        reason = reason.replace('barrier or speed limits active', 'active').replace(
            'barrier conflicts with the speed limits: row relaxed', 'conflict, row relaxed')
        lines.append(
            f"| {r['t'] - t_c:+.1f} | {r['d_surf']:.2f} | {r['bearing_deg']:.0f} | "
            f"{r['scan_hits']}/{r['scan_cells']} | {trk} | {est} | {f(r['trk_dir_err'], 0)} | "
            f"{r['trk_cells']}, {f(r['trk_cells_min_d'])} | {mrow} | "
            f"{f(r['hmin'])}, {r['hmin_src']}, {r['hmin_kind']} | {f(r.get('hmin_lead'))}/{f(r.get('hmin_body'))}/{f(r.get('hmin_stop'))} | {r['ctrl_status']} {reason} | "
            f"{r['v']:.2f}, {r['w']:.2f} |")
    lines.append('')
    text = '\n'.join(lines)
    (out / 'section.md').write_text(text + '\n')
    print(text)
    return summary


if __name__ == '__main__':
    allsum = [analyse(w) for w in sys.argv[1:]]
    (HERE / 'summaries.json').write_text(json.dumps(allsum, indent=1))
