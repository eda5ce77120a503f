# `promtool test rules deploy/prometheus/crane-planner.rules.test.yml
# deploy/prometheus/crane-planner.rules.slow.test.yml`, run by tests/prometheus_rules.rs.
# This file: the alerts over hour-long series (rates over 5 min, `for` 10-15 min),
# evaluated every minute; the ones with a `for` of at most 5 min are in
# crane-planner.rules.test.yml, evaluated every 5 s. One test group per alert: each has a healthy series
# (a second crane, or the crane's good minutes) that must never alert, a brief
# glitch shorter than the alert's `for` that must not fire, a failure that must
# fire (with its labels and annotations), and a recovery that must clear it.
# promtool compares the firing alerts only, exactly: an empty `exp_alerts` means
# "nothing fires" (a pending alert does not count).
rule_files:
  - crane-planner.rules.yml
evaluation_interval: 1m

tests:
  # --- CraneCycleOverruns: > 5 per 5 min, for 10 min -----------------------------
  - name: cycle overruns
    interval: 1m
    input_series:
      # None for 10 min; a burst of 50 at 11 min (one stall: glitch); none; from
      # 31 min 2 per minute for 25 min; none again.
      - series: 'crane_cycle_overruns_total{job="crane-planner",instance="ipc1:9020"}'
        values: '0x10 50x19 52+2x24 100x15'
      - series: 'crane_cycle_overruns_total{job="crane-planner",instance="ipc2:9020"}'
        values: '3x70'
    alert_rule_test:
      - {eval_time: 10m, alertname: CraneCycleOverruns, exp_alerts: []}
      - {eval_time: 14m, alertname: CraneCycleOverruns, exp_alerts: []}
      - {eval_time: 25m, alertname: CraneCycleOverruns, exp_alerts: []}
      - {eval_time: 38m, alertname: CraneCycleOverruns, exp_alerts: []}
      - eval_time: 50m
        alertname: CraneCycleOverruns
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020"}
            exp_annotations:
              description: '10 control cycles in the last 5 minutes were missed or late on ipc1:9020. A late cycle publishes its speed reference late and places the switch points late: moves stop less accurately, and a stalled loop stops the systemd watchdog pings.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranecycleoverruns'
              summary: 'ipc1:9020: control cycles are missed or late'
      - {eval_time: 62m, alertname: CraneCycleOverruns, exp_alerts: []}

  # --- CraneCycleLatenessHigh: p99 > 5 ms, for 10 min ----------------------------
  # 100 cycles/s. Healthy minutes: every cycle late by under 0.5 ms. Bad minutes:
  # 200 of 6000 cycles (3.3 %) late by 5-10 ms, p99 8.5 ms. Bad 10-14 min (glitch)
  # and 30-55 min (failure).
  - name: cycle lateness
    interval: 1m
    input_series:
      - series: 'crane_cycle_lateness_seconds_bucket{job="crane-planner",instance="ipc1:9020",le="0.0005"}'
        values: '0+6000x10 65800+5800x3 89200+6000x15 185000+5800x24 330200+6000x14'
      - series: 'crane_cycle_lateness_seconds_bucket{job="crane-planner",instance="ipc1:9020",le="0.005"}'
        values: '0+6000x10 65800+5800x3 89200+6000x15 185000+5800x24 330200+6000x14'
      - series: 'crane_cycle_lateness_seconds_bucket{job="crane-planner",instance="ipc1:9020",le="0.01"}'
        values: '0+6000x70'
      - series: 'crane_cycle_lateness_seconds_bucket{job="crane-planner",instance="ipc1:9020",le="+Inf"}'
        values: '0+6000x70'
      - series: 'crane_cycle_lateness_seconds_bucket{job="crane-planner",instance="ipc2:9020",le="0.0005"}'
        values: '0+6000x70'
      - series: 'crane_cycle_lateness_seconds_bucket{job="crane-planner",instance="ipc2:9020",le="+Inf"}'
        values: '0+6000x70'
    alert_rule_test:
      - {eval_time: 9m, alertname: CraneCycleLatenessHigh, exp_alerts: []}
      - {eval_time: 20m, alertname: CraneCycleLatenessHigh, exp_alerts: []}
      - {eval_time: 38m, alertname: CraneCycleLatenessHigh, exp_alerts: []}
      - eval_time: 50m
        alertname: CraneCycleLatenessHigh
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020"}
            exp_annotations:
              description: 'The 99th percentile of the control cycle''s wake-up lateness on ipc1:9020 has been above 5 ms (half of a 10 ms cycle) for 10 minutes: the machine is starving the control thread (docs/RESULTS.md measured 0.26 ms on an idle PC).'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranecyclelatenesshigh'
              summary: 'ipc1:9020: control cycle p99 lateness 8.5ms'
      - {eval_time: 62m, alertname: CraneCycleLatenessHigh, exp_alerts: []}
    promql_expr_test:
      - expr: crane:cycle_lateness_seconds:p99_5m
        eval_time: 50m
        exp_samples:
          - labels: 'crane:cycle_lateness_seconds:p99_5m{job="crane-planner",instance="ipc1:9020"}'
            value: 8.499999999999999E-03
          - labels: 'crane:cycle_lateness_seconds:p99_5m{job="crane-planner",instance="ipc2:9020"}'
            value: 0.000495

  # --- CraneLearnedDelayDrift: > 40 % off dead_time_s for 15 min -----------------
  - name: learned delay drift
    interval: 1m
    input_series:
      - series: 'crane_configured_delay_seconds{job="crane-planner",instance="ipc1:9020",axis="trolley"}'
        values: '0.15x80'
      # 0.15 (not learned yet), 0.19 (+27 %: normal), 0.25 for 5 min (glitch),
      # 0.18, 0.26 (+73 %) for 30 min, 0.16 after command 4 and a new lesson.
      - series: 'crane_learned_delay_seconds{job="crane-planner",instance="ipc1:9020",axis="trolley"}'
        values: '0.15x5 0.19x5 0.25x4 0.18x10 0.26x29 0.16x20'
      # dead_time_s = 0 (a drive without delay) is no reference to drift from.
      - series: 'crane_configured_delay_seconds{job="crane-planner",instance="ipc2:9020",axis="trolley"}'
        values: '0x80'
      - series: 'crane_learned_delay_seconds{job="crane-planner",instance="ipc2:9020",axis="trolley"}'
        values: '0.02x80'
    alert_rule_test:
      - {eval_time: 10m, alertname: CraneLearnedDelayDrift, exp_alerts: []}
      - {eval_time: 14m, alertname: CraneLearnedDelayDrift, exp_alerts: []}
      - {eval_time: 30m, alertname: CraneLearnedDelayDrift, exp_alerts: []}
      - {eval_time: 38m, alertname: CraneLearnedDelayDrift, exp_alerts: []}
      - eval_time: 45m
        alertname: CraneLearnedDelayDrift
        exp_alerts:
          - exp_labels: {severity: info, job: crane-planner, instance: "ipc1:9020", axis: trolley}
            exp_annotations:
              description: 'The drive delay axis trolley on ipc1:9020 learned differs from the configured dead_time_s by more than 40 %. The planner uses the learned value, so moves are still placed right; but the config no longer describes the drive (a drive parameter, a laser or the PLC link changed), and a reset (command 4) or a new state directory would start from the wrong value.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranelearneddelaydrift'
              summary: 'ipc1:9020 trolley: learned delay 73.33% off dead_time_s'
      - {eval_time: 60m, alertname: CraneLearnedDelayDrift, exp_alerts: []}

  # --- CraneLearnedSpeedRatioDrift: > 5 % off 1.0 for 15 min ---------------------
  - name: learned speed ratio drift
    interval: 1m
    input_series:
      - series: 'crane_learned_speed_ratio{job="crane-planner",instance="ipc1:9020",axis="bridge"}'
        values: '1x5 0.98x5 0.92x4 0.99x10 0.93x29 1x20'
      - series: 'crane_learned_speed_ratio{job="crane-planner",instance="ipc2:9020",axis="bridge"}'
        values: '1.03x80'
    alert_rule_test:
      - {eval_time: 10m, alertname: CraneLearnedSpeedRatioDrift, exp_alerts: []}
      - {eval_time: 14m, alertname: CraneLearnedSpeedRatioDrift, exp_alerts: []}
      - {eval_time: 38m, alertname: CraneLearnedSpeedRatioDrift, exp_alerts: []}
      - eval_time: 45m
        alertname: CraneLearnedSpeedRatioDrift
        exp_alerts:
          - exp_labels: {severity: info, job: crane-planner, instance: "ipc1:9020", axis: bridge}
            exp_annotations:
              description: 'The measured/commanded speed ratio of axis bridge on ipc1:9020 is more than 5 % away from 1.0: the drive runs that much slower or faster than its reference (slip, wheel wear, setpoint scaling). The planner compensates within 0.85-1.15; beyond it moves fail.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranelearnedspeedratiodrift'
              summary: 'ipc1:9020 bridge: speed ratio 7% off 1.0'
      - {eval_time: 60m, alertname: CraneLearnedSpeedRatioDrift, exp_alerts: []}

  # --- CraneModbusExceptions: > 10 per 5 min, for 10 min -------------------------
  - name: modbus exceptions
    interval: 1m
    input_series:
      # code 2: a burst of 40 at 11 min (an HMI reading a wrong address once:
      # glitch); from 31 min 4 per minute for 25 min. code 11: 1 per 5 min.
      - series: 'crane_modbus_exceptions_total{job="crane-planner",instance="ipc1:9020",code="2"}'
        values: '0x10 40x19 44+4x24 140x15'
      - series: 'crane_modbus_exceptions_total{job="crane-planner",instance="ipc1:9020",code="11"}'
        values: '0+0.2x70'
      - series: 'crane_modbus_exceptions_total{job="crane-planner",instance="ipc2:9020",code="2"}'
        values: '7x70'
    alert_rule_test:
      - {eval_time: 10m, alertname: CraneModbusExceptions, exp_alerts: []}
      - {eval_time: 14m, alertname: CraneModbusExceptions, exp_alerts: []}
      - {eval_time: 25m, alertname: CraneModbusExceptions, exp_alerts: []}
      - {eval_time: 38m, alertname: CraneModbusExceptions, exp_alerts: []}
      - eval_time: 50m
        alertname: CraneModbusExceptions
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020"}
            exp_annotations:
              description: 'ipc1:9020 answered 21 Modbus requests with an exception in the last 5 minutes. A PLC that gets exceptions gets no data: its block''s STATUS shows 16#80C1-16#80C3, and a PLC whose heartbeat writes fail loses the link.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranemodbusexceptions'
              summary: 'ipc1:9020: Modbus exceptions rising'
      - {eval_time: 62m, alertname: CraneModbusExceptions, exp_alerts: []}

  # --- CraneModbusDenied: > 5 per 5 min, for 10 min -----------------------------
  - name: modbus denied
    interval: 1m
    input_series:
      # Refused connections: a burst of 30 at 11 min (glitch), then from 31 min
      # 2 per minute for 25 min (a client outside server.clients retrying).
      - series: 'crane_modbus_connections_refused_total{job="crane-planner",instance="ipc1:9020"}'
        values: '0x10 30x19 32+2x24 80x15'
      - series: 'crane_modbus_frames_rejected_total{job="crane-planner",instance="ipc1:9020"}'
        values: '0x70'
      # Writes from outside server.writers (exception 01).
      - series: 'crane_modbus_exceptions_total{job="crane-planner",instance="ipc1:9020",code="1"}'
        values: '0x70'
      # ipc2: a write from a reader now and then, far below the threshold.
      - series: 'crane_modbus_connections_refused_total{job="crane-planner",instance="ipc2:9020"}'
        values: '0x70'
      - series: 'crane_modbus_frames_rejected_total{job="crane-planner",instance="ipc2:9020"}'
        values: '0x70'
      - series: 'crane_modbus_exceptions_total{job="crane-planner",instance="ipc2:9020",code="1"}'
        values: '0x19 1x19 2x19 3x10'
    alert_rule_test:
      - {eval_time: 10m, alertname: CraneModbusDenied, exp_alerts: []}
      - {eval_time: 14m, alertname: CraneModbusDenied, exp_alerts: []}
      - {eval_time: 25m, alertname: CraneModbusDenied, exp_alerts: []}
      - {eval_time: 38m, alertname: CraneModbusDenied, exp_alerts: []}
      - eval_time: 50m
        alertname: CraneModbusDenied
        exp_alerts:
          - exp_labels: {severity: warning, job: crane-planner, instance: "ipc1:9020"}
            exp_annotations:
              description: 'ipc1:9020 turned away 10 requests or connections in the last 5 minutes: writes from outside server.writers, connections from outside server.clients, frames the guard rejected. Something on the plant network talks to the crane that should not.'
              runbook_url: 'file:///usr/share/doc/crane-planner/OPERATIONS.md#cranemodbusdenied'
              summary: 'ipc1:9020: Modbus clients denied'
      - {eval_time: 62m, alertname: CraneModbusDenied, exp_alerts: []}
