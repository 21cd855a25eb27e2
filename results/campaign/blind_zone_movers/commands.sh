#!/bin/bash
# Exact commands used for /work/runs/mover_analysis (run from this directory, one episode at a time).
set -e
cd /work/runs/mover_analysis
# contact list of the campaign
(cd /work/main && PYTHONPATH=/work/main /work/main/.venv/bin/python -m dlgp_cbf_ros.bench.contacts /work/runs/c_round/round_static_325) > contacts.txt
W="crowds_0_016 crowds_0_029 crowds_0_047 crowds_0_054 crowds_0_061 crowds_0_066 clutter_0_011 clutter_0_021 clutter_0_013 clutter_0_086 corridors_0_017 corridors_0_022 corridors_0_032 corridors_0_035 crowds_0_058"
# re-run each episode with a bag (run_one.sh = launch_all ... --bag, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
for w in $W; do (time ./run_one.sh $w) > log_$w.txt 2>&1; done
# analysis: per-world timeline.csv, summary.json, section.md; all sections in analysis_out.md
PYTHONPATH=/work/main /work/main/.venv/bin/python analyze.py $W > analysis_out.md
PYTHONPATH=/work/main /work/main/.venv/bin/python make_table.py $W > table.md
# spot checks used in the report
PYTHONPATH=/work/main /work/main/.venv/bin/python trace_cell.py crowds_0_016 6 0.46 0.48 30
PYTHONPATH=/work/main /work/main/.venv/bin/python tracks_near.py crowds_0_061 11 32.65 33.0 33.3
PYTHONPATH=/work/main /work/main/.venv/bin/python tracks_near.py corridors_0_017 2 5.9 6.9 7.3 7.7 8.0
PYTHONPATH=/work/main /work/main/.venv/bin/python tracks_near.py crowds_0_054 9 20.3 22.3 22.5 28.7 31.0 31.6
PYTHONPATH=/work/main /work/main/.venv/bin/python debug_rows.py crowds_0_016 42.7 43.0
