order: 20
title: "Controller tuning: the tuned locomotion defaults"
setting: >-
  A `t2e tune` study from the hand-set locomotion parameters (`-c talk2escape/assets/configs/locomotion_untuned.yaml`)
  over the 24 fields of `space.yaml`, with six hand-made start points (`start_points/`, one deterministic trial
  each: swing damping and trunk height varied around an earlier study's best). The objective is the target
  scenario (`field_payload_1kg`: the field fault preset with an unannounced 1 kg on the trunk) relative to the
  base configuration, plus 10x any other training scenario's excess beyond 3 %. Its best trial is the package's
  locomotion default (`best.yaml`); the report re-scores every scenario on held-out seeds.
measured: >-
  commit c930178 on a 2-core machine (study 162 s with 1 worker, held-out report 79 s with 2 workers); the folder
  keeps the study's `tune.yaml`, `best.yaml` and `report/report.json`
commands:
  - >-
    t2e tune --space docs/tuning/tuned_defaults/space.yaml --scenarios field_payload_1kg,stand_push,corridor_door,goto
    --objective target-guarded --guard-slack 0.03 --train-seeds 0,1,2 --heldout-seeds 100,101,102 --trials 7
    --workers 1 --study runs/tuned_defaults --sampler random --no-report
    -c talk2escape/assets/configs/locomotion_untuned.yaml
    $(for f in docs/tuning/tuned_defaults/start_points/*.yaml; do echo --start-from $f; done)
  - t2e tune report --study runs/tuned_defaults --report-scenarios all --workers 2
