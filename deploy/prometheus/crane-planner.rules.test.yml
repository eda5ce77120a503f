# `promtool test rules deploy/prometheus/crane-planner.rules.test.yml
# deploy/prometheus/crane-planner.rules.slow.test.yml`, run by tests/prometheus_rules.rs.
# This file: the alerts with a `for` of at most 5 min, evaluated every 5 s; the ones
# over hour-long series (rates over 5 min, `for` 10-15 min) are in
# crane-planner.rules.slow.test.yml, evaluated every minute. One test group per alert: each has a healthy series
# (a second crane, or the crane's good minutes) that must never alert, a brief
# glitch shorter than the alert's `for` that must not fire, a failure that must
# fire (with its labels and annotations), and a recovery that must clear it.
# promtool compares the firing alerts only, exactly: an empty `exp_alerts` means
# "nothing fires" (a pending alert does not count).
rule_files:
  - crane-planner.rules.yml
evaluation_interval: 5s

tests:
  # --- CranePlannerDown: `up == 0` for 1 m --------------------------------------
  - name: daemon down
    interval: 15s
    input_series:
      # ipc1: up until 2 m, a 30 s restart (glitch), up, down 5 m-6 m45 s, up again.
      - series: 'up{job="crane-planner",instance="ipc1:9020"}'
        values: '1x8 0x1 1x8 0x7 1x5'
      - series: 'up{job="crane-planner",instance="ipc2:9020"}'
        values: '1x33'
      # Another job's target is not a crane.
      - series: 'up{job="node",instance="ipc1:9100"}'
        values: '0x33'
    alert_rule_test:
      - {eval_time: 2m, alertname: CranePlannerDown, exp_alerts: []}
      - {eval_time: 150s, alertname: CranePlannerDown, exp_alerts: []}
      - {eval_time: 4m, alertname: CranePlannerDown, exp_alerts: []}
      - {eval_time: 5m30s, alertname: CranePlannerDown, exp_alerts: []}
      - eval_time: 6m15s
        alertname: CranePlannerDown
        exp_alerts:
          - exp_labels: {severity: critical, job: crane-planner, instance: "ipc1:9020"}
            exp_annotations:
              description: 'Prometheus has not scraped ipc1:9020 (job crane-planner) for 1 minute. If the daemon is gone the PLC has stopped the crane on the missing controller heartbeat and no move can run; it may also be only the console (http.listen) or the network to it.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#craneplannerdown'
              summary: 'crane-planner on ipc1:9020 is not answering'
      - {eval_time: 7m, alertname: CranePlannerDown, exp_alerts: []}

  # --- CranePlcHeartbeatLost: `crane_plc_alive == 0` for 10 s -------------------
  - name: plc heartbeat
    interval: 5s
    input_series:
      # Alive until 50 s, one scrape not alive at 55 s (glitch), alive, lost
      # 115-140 s, alive again from 145 s.
      - series: 'crane_plc_alive{job="crane-planner",instance="ipc1:9020",crane="bay-3 crane 2"}'
        values: '1x10 0 1x10 0x5 1x6'
      - series: 'crane_plc_alive{job="crane-planner",instance="ipc2:9020"}'
        values: '1x34'
    alert_rule_test:
      - {eval_time: 50s, alertname: CranePlcHeartbeatLost, exp_alerts: []}
      - {eval_time: 55s, alertname: CranePlcHeartbeatLost, exp_alerts: []}
      - {eval_time: 65s, alertname: CranePlcHeartbeatLost, exp_alerts: []}
      - {eval_time: 120s, alertname: CranePlcHeartbeatLost, exp_alerts: []}
      - eval_time: 125s
        alertname: CranePlcHeartbeatLost
        exp_alerts:
          - exp_labels: {severity: critical, job: crane-planner, instance: "ipc1:9020", crane: "bay-3 crane 2"}
            exp_annotations:
              description: 'The daemon on ipc1:9020 has seen plc.heartbeat unchanged for longer than control.heartbeat_timeout_ms (or never changing since it started). It stops every moving axis and refuses every move (fault 1); the crane cannot be positioned until the PLC writes its heartbeat again and resets the fault (command 3).'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#craneplcheartbeatlost'
              summary: 'ipc1:9020: the PLC heartbeat is not alive'
      - {eval_time: 145s, alertname: CranePlcHeartbeatLost, exp_alerts: []}
      - {eval_time: 170s, alertname: CranePlcHeartbeatLost, exp_alerts: []}

  # --- CraneFaultLatched: `crane_axis_fault > 0` for 30 s, by code ---------------
  - name: fault latched
    interval: 10s
    input_series:
      # trolley: fault 6 for one scrape at 50 s, reset by the PLC at once
      # (glitch); fault 1 latched 110-220 s; fault 4 latched 280-390 s.
      - series: 'crane_axis_fault{job="crane-planner",instance="ipc1:9020",axis="trolley"}'
        values: '0x4 6 0x5 1x11 0x5 4x11 0x5'
      # bridge: fault 11 latched 100-300 s, then fault 12 from 400 s.
      - series: 'crane_axis_fault{job="crane-planner",instance="ipc1:9020",axis="bridge"}'
        values: '0x9 11x20 0x9 12x5'
      - series: 'crane_axis_fault{job="crane-planner",instance="ipc2:9020",axis="trolley"}'
        values: '0x45'
    alert_rule_test:
      - {eval_time: 40s, alertname: CraneFaultLatched, exp_alerts: []}
      - {eval_time: 60s, alertname: CraneFaultLatched, exp_alerts: []}
      - {eval_time: 120s, alertname: CraneFaultLatched, exp_alerts: []}
      - eval_time: 150s
        alertname: CraneFaultLatched
        exp_alerts:
          - exp_labels: {severity: critical, code: "1", job: crane-planner, instance: "ipc1:9020", axis: trolley}
            exp_annotations:
              description: 'Axis trolley on ipc1:9020 has held fault 1 for 30 s: it takes no move until the PLC clears it with command 3, after the cause is gone. The fault''s meaning, what raised it and what the crane did: docs/PLC.md, "Fault codes".'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#fault-1'
              summary: 'ipc1:9020 trolley: fault 1 latched (PLC heartbeat lost)'
          - exp_labels: {severity: critical, code: "11", job: crane-planner, instance: "ipc1:9020", axis: bridge}
            exp_annotations:
              description: 'Axis bridge on ipc1:9020 has held fault 11 for 30 s: it takes no move until the PLC clears it with command 3, after the cause is gone. The fault''s meaning, what raised it and what the crane did: docs/PLC.md, "Fault codes".'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#fault-11'
              summary: 'ipc1:9020 bridge: fault 11 latched (the axis moves against its speed reference or faster than it allows)'
      - eval_time: 330s
        alertname: CraneFaultLatched
        exp_alerts:
          - exp_labels: {severity: warning, code: "4", job: crane-planner, instance: "ipc1:9020", axis: trolley}
            exp_annotations:
              description: 'Axis trolley on ipc1:9020 has held fault 4 for 30 s: it takes no move until the PLC clears it with command 3, after the cause is gone. The fault''s meaning, what raised it and what the crane did: docs/PLC.md, "Fault codes".'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#fault-4'
              summary: 'ipc1:9020 trolley: fault 4 latched (target outside the axis limits)'
      - {eval_time: 420s, alertname: CraneFaultLatched, exp_alerts: []}
      - eval_time: 440s
        alertname: CraneFaultLatched
        exp_alerts:
          - exp_labels: {severity: warning, code: "12", job: crane-planner, instance: "ipc1:9020", axis: bridge}
            exp_annotations:
              description: 'Axis bridge on ipc1:9020 has held fault 12 for 30 s: it takes no move until the PLC clears it with command 3, after the cause is gone. The fault''s meaning, what raised it and what the crane did: docs/PLC.md, "Fault codes".'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#fault-12'
              summary: 'ipc1:9020 bridge: fault 12 latched (guided commissioning failed)'

  # --- CraneMoveMissedTarget: |error| > 5 mm for 1 min ---------------------------
  - name: move missed target
    interval: 30s
    input_series:
      # No move before 60 s (no series), 1.2 mm, a move 8 mm short at 150 s put
      # right by the next at 180 s (glitch), 12 mm long 270-420 s, 0.8 mm after.
      - series: 'crane_last_move_error_meters{job="crane-planner",instance="ipc1:9020",axis="trolley"}'
        values: '_x1 0.0012x2 -0.008 0.002x2 -0.012x5 0.0008x4'
      - series: 'crane_last_move_error_meters{job="crane-planner",instance="ipc2:9020",axis="trolley"}'
        values: '0.004x16'
    alert_rule_test:
      - {eval_time: 90s, alertname: CraneMoveMissedTarget, exp_alerts: []}
      - {eval_time: 150s, alertname: CraneMoveMissedTarget, exp_alerts: []}
      - {eval_time: 210s, alertname: CraneMoveMissedTarget, exp_alerts: []}
      - eval_time: 360s
        alertname: CraneMoveMissedTarget
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020", axis: trolley}
            exp_annotations:
              description: 'The last move of axis trolley on ipc1:9020 ended 12.0 mm (target minus laser at standstill) from its target, beyond the 5 mm positioning accuracy, and no better move has followed it for a minute.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranemovemissedtarget'
              summary: 'ipc1:9020 trolley: last move stopped 12.0 mm from its target'
      - {eval_time: 450s, alertname: CraneMoveMissedTarget, exp_alerts: []}

  # --- CraneResidualSwayHigh: > 0.5° for 1 min -----------------------------------
  - name: residual sway
    interval: 30s
    input_series:
      - series: 'crane_last_move_residual_sway_degrees{job="crane-planner",instance="ipc1:9020",axis="bridge"}'
        values: '0.12x3 0.9 0.2x2 1.4x5 0.1x4'
      - series: 'crane_last_move_residual_sway_degrees{job="crane-planner",instance="ipc2:9020",axis="bridge"}'
        values: '0.45x16'
    alert_rule_test:
      - {eval_time: 60s, alertname: CraneResidualSwayHigh, exp_alerts: []}
      - {eval_time: 150s, alertname: CraneResidualSwayHigh, exp_alerts: []}
      - {eval_time: 210s, alertname: CraneResidualSwayHigh, exp_alerts: []}
      - eval_time: 330s
        alertname: CraneResidualSwayHigh
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020", axis: bridge}
            exp_annotations:
              description: 'The load was still swinging 1.40° (model estimate, 1.5 s after the motion ended) after the last move of axis bridge on ipc1:9020, beyond the 0.5° limit, and no better move has followed it for a minute.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#craneresidualswayhigh'
              summary: 'ipc1:9020 bridge: last move left 1.40° of sway'
      - {eval_time: 450s, alertname: CraneResidualSwayHigh, exp_alerts: []}

  # --- CraneScrapeSlow: > 0.5 s for 5 min ----------------------------------------
  - name: scrape slow
    interval: 15s
    input_series:
      # 2 ms; one 2 s scrape at 2 min (glitch); 0.8 s from 5 min to 12 min; 2 ms.
      - series: 'scrape_duration_seconds{job="crane-planner",instance="ipc1:9020"}'
        values: '0.002x7 2 0.002x11 0.8x28 0.002x12'
      - series: 'scrape_duration_seconds{job="crane-planner",instance="ipc2:9020"}'
        values: '0.003x60'
      - series: 'scrape_duration_seconds{job="node",instance="ipc1:9100"}'
        values: '0.9x60'
    alert_rule_test:
      - {eval_time: 2m, alertname: CraneScrapeSlow, exp_alerts: []}
      - {eval_time: 150s, alertname: CraneScrapeSlow, exp_alerts: []}
      - {eval_time: 9m, alertname: CraneScrapeSlow, exp_alerts: []}
      - eval_time: 11m
        alertname: CraneScrapeSlow
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020"}
            exp_annotations:
              description: 'Scraping ipc1:9020/metrics has taken more than 0.5 s for 5 minutes (it renders in well under a millisecond). The console shares the daemon''s runtime and the network with the Modbus server: a slow console is a sign of a flood of console requests, a starved machine or a congested link to the PLC''s network.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranescrapeslow'
              summary: 'ipc1:9020: /metrics takes 800ms'
      - {eval_time: 13m, alertname: CraneScrapeSlow, exp_alerts: []}
