#!/bin/bash
# Re-run one campaign episode with a bag (lockstep, deterministic). Usage: run_one.sh <world>
set -e
w=$1
C=/work/runs/c_round/round_static_325
cd /work/main
PYTHONPATH=/work/main ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST /work/main/.venv/bin/python -m dlgp_cbf_ros.launch_all \
  --world $C/worlds/$w.yaml --method dlgp_cbf_plus --params /work/runs/c_round/round_outlines_on.yaml \
  --out /work/runs/mover_analysis/$w --quiet --no-figures --bag
