# Paper Tables 1-3 of the third wave, regenerated from these models by
#   python benchmarks/paper_tables.py --manifest benchmarks/configs/paper_tables_wave3.yaml --threads 2
# (scores every row on the held-out towns 21 + 22; results in benchmarks/results/paper_tables_wave3.{json,md}).
# Data: benchmarks/make_synthetic_splits.sh and benchmarks/make_more_train_towns.sh (/work/data); the run
# directories under /work/runs are made by the commands given per row. Val town 15 is the only tuning split.
test: [/work/data/ex/test]
profile: lite

table1:
  ipm:
    baseline: ipm
    command: skyeye evaluate models/skyeye_lite.onnx /work/data/ex/test --baseline ipm
  supervised:  # the same network, towns and schedule as the SkyEye row: the 18-town continuation of session 6
               # (34.12 held-out); the shipped models/supervised_lite.onnx is since the rows-4 shape (36.12, a second
               # lr cycle on a grown network, models/README.md), which has no SkyEye row of the same budget to pair with
    model: "git:7168956:models/supervised_lite.onnx"
    labels: gt
    train: town seeds 11-14, 16-19, 24, 25 (session 3, 3 000 frames), then 27-34 (session 6, 5 400 frames in all)
    samples: 35320
    command: "ROWS=supervised OUT=/work/runs/s6 bash benchmarks/train_lite_18towns.sh (--init the session-3 10-town run)"
  skyeye:
    model: models/skyeye_lite.onnx
    labels: pseudo
    train: town seeds 11-14, 16-19, 24, 25 (session 3), then 27-34 (5 400 frames in all), pseudolabels with building footprints (building_extrude_m 4)
    samples: 36520
    command: "DATA=/work/data/ex_ext4 ROWS=skyeye SKYEYE_INIT=models/skyeye_lite.pt OUT=/work/runs/s8_ext4 bash benchmarks/train_lite_18towns.sh (--init the session-3 10-town model; models/README.md)"

table2:
  percents: [1, 10, 100]
  train: >-
    town seeds 11-14 (/work/data/ex/train, 1 200 frames, 300 per town); 1 % = 12 frames, 10 % = 120 frames,
    best checkpoint by the val town's curve (pseudolabels for SkyEye and SkyEye*, BEV GT for supervised);
    SkyEye's implicit stage: /work/runs/implicit_long (300 + 1 200 steps on towns 11-14, val FV mIoU 50.5 -> 60.0:
    `skyeye train /work/data/ex/train --stage implicit --init /work/runs/implicit/last.pt --out /work/runs/implicit_long
    --steps 1200 --num-threads 2 --val /work/data/ex/val --val-every 150`); SkyEye* and supervised start from the
    ImageNet backbone
  runs:
    skyeye_1: {model: /work/runs/table2_1pct_implong/skyeye/best.pt, labels: pseudo, percent: 1, steps: 300,
               command: "ROWS=skyeye IMPLICIT=/work/runs/implicit_long/last.pt OUT=/work/runs/table2_1pct_implong benchmarks/table2_fraction.sh 1 300 50",
               note: "the 300-step implicit stage of session 2 gave 15.41 here"}
    skyeye_noimpl_1: {model: /work/runs/table2_1pct/skyeye_noimpl/best.pt, labels: pseudo, percent: 1, steps: 300,
                      command: benchmarks/table2_fraction.sh 1 300 50}
    supervised_1: {model: /work/runs/table2_1pct/supervised/best.pt, labels: gt, percent: 1, steps: 300,
                   command: benchmarks/table2_fraction.sh 1 300 50}
    skyeye_10: {model: /work/runs/table2_10pct/skyeye/best.pt, labels: pseudo, percent: 10, steps: 1500,
                command: IMPLICIT=/work/runs/implicit_long/last.pt benchmarks/table2_fraction.sh 10 1500 150}
    skyeye_noimpl_10: {model: /work/runs/table2_10pct/skyeye_noimpl/best.pt, labels: pseudo, percent: 10,
                       steps: 1500, command: benchmarks/table2_fraction.sh 10 1500 150}
    supervised_10: {model: /work/runs/table2_10pct/supervised/best.pt, labels: gt, percent: 10, steps: 1500,
                    command: benchmarks/table2_fraction.sh 10 1500 150}
    skyeye_100: {model: /work/runs/table2_100pct/skyeye/best.pt, labels: pseudo, percent: 100, steps: 2830,
                 command: "ROWS=skyeye OUT=/work/runs/table2_100pct benchmarks/table2_fraction.sh 100 2830 200",
                 note: "the supervised reference's schedule from the implicit_long init, as the other rows; session 7 (the session-2 4-town model, git:544cdbc:models/skyeye_lite.onnx, made on another schedule, scored 30.09)"}
    supervised_100: {model: "git:d45d30b:models/supervised_lite.onnx", labels: gt, percent: 100, steps: 2830,
                     command: "skyeye train /work/data/ex/train --stage explicit --labels gt --out RUN --steps 2830 --num-threads 2 --val /work/data/ex/val --val-every 200",
                     note: the session-2 4-town supervised reference}
    skyeye_noimpl_100: {model: /work/runs/table2_100pct/skyeye_noimpl/best.pt, labels: pseudo, percent: 100,
                        steps: 2830, command: "ROWS=skyeye_noimpl OUT=/work/runs/table2_100pct benchmarks/table2_fraction.sh 100 2830 200",
                        note: "the supervised reference's schedule; session 5, 57.6 min"}
  repeats:  # the 1 % cells again with --seed 1 (12 other frames, head init, order): how much of a 1 % gap is noise
    skyeye_1_seed1: {model: /work/runs/table2_1pct_seed1/skyeye/best.pt, labels: pseudo, percent: 1, steps: 300,
                     command: "SEED=1 ROWS=\"skyeye skyeye_noimpl\" IMPLICIT=/work/runs/implicit_long/last.pt OUT=/work/runs/table2_1pct_seed1 benchmarks/table2_fraction.sh 1 300 50"}
    skyeye_noimpl_1_seed1: {model: /work/runs/table2_1pct_seed1/skyeye_noimpl/best.pt, labels: pseudo, percent: 1,
                            steps: 300, command: "SEED=1 ROWS=\"skyeye skyeye_noimpl\" IMPLICIT=/work/runs/implicit_long/last.pt OUT=/work/runs/table2_1pct_seed1 benchmarks/table2_fraction.sh 1 300 50"}

table3:
  full: {model: /work/runs/table2_10pct/skyeye/best.pt, labels: pseudo, percent: 10, steps: 1500,
         command: benchmarks/table2_fraction.sh 10 1500 150, note: the SkyEye row of Table 2 at 10 %}
  no_accum: {model: /work/runs/table3/no_accum/run/best.pt, labels: pseudo, percent: 10, steps: 1500,
             command: benchmarks/table3_rows.sh no_accum}
  ipm: {model: /work/runs/table3/ipm/run/best.pt, labels: pseudo, percent: 10, steps: 1500,
        command: benchmarks/table3_rows.sh ipm}
  points: {model: /work/runs/table3/points/run/best.pt, labels: pseudo, percent: 10, steps: 1500,
           command: benchmarks/table3_rows.sh points}
  cluster: {model: /work/runs/table3/cluster/run/best.pt, labels: pseudo, percent: 10, steps: 1500,
            command: benchmarks/table3_rows.sh cluster}
