# Pseudolabels with building points voting 4 m behind them (tuned on val towns 15 and 20: building 57 -> 75 and
# 54 -> 76 IoU, coverage 6 -> 31 %; docs/pseudolabels.md). Everything else is skyeye_core/profiles/pseudolabels.yaml.
building_extrude_m: 4
