#!/bin/bash
# Table 2 at 1 % of the labels: 12 frames (3 per town), 300 steps = the paper's 100 epochs (benchmarks/table2_fraction.sh).
exec "$(dirname "$0")/table2_fraction.sh" 1 300 50
