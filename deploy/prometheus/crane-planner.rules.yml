# Prometheus recording and alerting rules for crane-planner (Prometheus 2.x).
#
# Install: copy to /etc/prometheus/ (the .deb ships it in
# /usr/share/doc/crane-planner/prometheus/), list it under `rule_files:` and scrape
# every crane's console with `job_name: crane-planner` (docs/OPERATIONS.md, "Scraping a
# plant"). Each alert's runbook is a section of docs/OPERATIONS.md, installed as
# /usr/share/doc/crane-planner/OPERATIONS.md; rewrite the runbook_url prefix to your
# own copy (a wiki, a Git web view) if the alert receivers cannot open file:// links.
#
# The thresholds are the contract's figures (docs/OPERATIONS.md says where each one
# comes from); a crane with other tolerances edits the number in the expression.
# Tested by deploy/prometheus/crane-planner.rules.test.yml and
# crane-planner.rules.slow.test.yml (`promtool test rules`, run by tests/prometheus_rules.rs).
groups:
  - name: crane-planner.recording
    rules:
      # p99 of the control cycle's wake-up lateness over 5 min, per daemon.
      - record: crane:cycle_lateness_seconds:p99_5m
        expr: histogram_quantile(0.99, rate(crane_cycle_lateness_seconds_bucket[5m]))
      # Control cycles that were missed or late, per second over 5 min.
      - record: crane:cycle_overruns:rate5m
        expr: rate(crane_cycle_overruns_total[5m])
      # Modbus exception responses per second over 5 min, all codes together.
      - record: crane:modbus_exceptions:rate5m
        expr: sum without (code) (rate(crane_modbus_exceptions_total[5m]))
      # What the daemon turned away per second over 5 min: writes from a client
      # outside server.writers and unknown function codes (exception 01),
      # connections from outside server.clients, frames the guard dropped.
      - record: crane:modbus_denied:rate5m
        expr: >-
          sum without (code) (rate(crane_modbus_exceptions_total{code="1"}[5m]))
          + rate(crane_modbus_connections_refused_total[5m])
          + rate(crane_modbus_frames_rejected_total[5m])
      # Learned delay against the configured dead_time_s: 0.3 = 30 % longer.
      - record: crane:learned_delay_drift:ratio
        expr: crane_learned_delay_seconds / (crane_configured_delay_seconds > 0) - 1
      # Learned speed ratio against the configured 1.0 (no slip): -0.04 = 4 % slip.
      - record: crane:learned_speed_ratio_drift:ratio
        expr: crane_learned_speed_ratio - 1
      # Moves finished per hour, per axis (the fleet dashboard's throughput).
      - record: crane:moves:rate1h
        expr: rate(crane_moves_total[1h]) * 3600

  - name: crane-planner.alerts
    rules:
      - alert: CranePlannerDown
        expr: up{job="crane-planner"} == 0
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "crane-planner on {{ $labels.instance }} is not answering"
          description: >-
            Prometheus has not scraped {{ $labels.instance }} (job {{ $labels.job }})
            for 1 minute. If the daemon is gone the PLC has stopped the crane on the
            missing controller heartbeat and no move can run; it may also be only the
            console (http.listen) or the network to it.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#craneplannerdown"

      - alert: CranePlcHeartbeatLost
        expr: crane_plc_alive == 0
        for: 10s
        labels:
          severity: critical
        annotations:
          summary: "{{ $labels.instance }}: the PLC heartbeat is not alive"
          description: >-
            The daemon on {{ $labels.instance }} has seen plc.heartbeat unchanged for
            longer than control.heartbeat_timeout_ms (or never changing since it
            started). It stops every moving axis and refuses every move (fault 1);
            the crane cannot be positioned until the PLC writes its heartbeat again
            and resets the fault (command 3).
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#craneplcheartbeatlost"

      - alert: CraneCycleOverruns
        expr: crane:cycle_overruns:rate5m * 300 > 5
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: control cycles are missed or late"
          description: >-
            {{ $value | printf "%.0f" }} control cycles in the last 5 minutes were
            missed or late on {{ $labels.instance }}. A late cycle publishes its speed
            reference late and places the switch points late: moves stop less
            accurately, and a stalled loop stops the systemd watchdog pings.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranecycleoverruns"

      - alert: CraneCycleLatenessHigh
        expr: crane:cycle_lateness_seconds:p99_5m > 0.005
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: control cycle p99 lateness {{ $value | humanizeDuration }}"
          description: >-
            The 99th percentile of the control cycle's wake-up lateness on
            {{ $labels.instance }} has been above 5 ms (half of a 10 ms cycle) for
            10 minutes: the machine is starving the control thread (docs/RESULTS.md
            measured 0.26 ms on an idle PC).
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranecyclelatenesshigh"

      - alert: CraneFaultLatched
        expr: crane_axis_fault > 0
        for: 30s
        labels:
          severity: >-
            {{ $c := printf "%.0f" $value }}{{ if or (eq $c "4") (eq $c "6") (eq $c "8") (eq $c "12") }}warning{{ else }}critical{{ end }}
          code: '{{ printf "%.0f" $value }}'
        annotations:
          summary: >-
            {{ $labels.instance }} {{ $labels.axis }}: fault {{ printf "%.0f" $value }} latched
            ({{ $c := printf "%.0f" $value }}{{ if eq $c "1" }}PLC heartbeat lost{{ else if eq $c "2" }}position implausible{{ else if eq $c "3" }}position stale or out of range{{ else if eq $c "4" }}target outside the axis limits{{ else if eq $c "5" }}rope length missing or out of range{{ else if eq $c "6" }}command not allowed in this state{{ else if eq $c "8" }}sway above max_start_sway_deg: the move was not started{{ else if eq $c "11" }}the axis moves against its speed reference or faster than it allows{{ else if eq $c "12" }}guided commissioning failed{{ else }}unknown code{{ end }})
          description: >-
            Axis {{ $labels.axis }} on {{ $labels.instance }} has held fault
            {{ printf "%.0f" $value }} for 30 s: it takes no move until the PLC clears
            it with command 3, after the cause is gone. The fault's meaning, what raised
            it and what the crane did: docs/PLC.md, "Fault codes".
          runbook_url: >-
            file:///usr/share/doc/crane-planner/OPERATIONS.md#fault-{{ printf "%.0f" $value }}

      - alert: CraneMoveMissedTarget
        # In mm: target minus laser at standstill, either sign.
        expr: abs(crane_last_move_error_meters) * 1000 > 5
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: >-
            {{ $labels.instance }} {{ $labels.axis }}: last move stopped
            {{ $value | printf "%.1f" }} mm from its target
          description: >-
            The last move of axis {{ $labels.axis }} on {{ $labels.instance }} ended
            {{ $value | printf "%.1f" }} mm (target minus laser at standstill) from its
            target, beyond the 5 mm positioning accuracy, and no better move has
            followed it for a minute.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranemovemissedtarget"

      - alert: CraneResidualSwayHigh
        expr: crane_last_move_residual_sway_degrees > 0.5
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} {{ $labels.axis }}: last move left {{ $value | printf \"%.2f\" }}° of sway"
          description: >-
            The load was still swinging {{ $value | printf "%.2f" }}° (model estimate,
            1.5 s after the motion ended) after the last move of axis
            {{ $labels.axis }} on {{ $labels.instance }}, beyond the 0.5° limit, and no
            better move has followed it for a minute.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#craneresidualswayhigh"

      - alert: CraneLearnedDelayDrift
        expr: abs(crane:learned_delay_drift:ratio) > 0.4
        for: 15m
        labels:
          severity: info
        annotations:
          summary: "{{ $labels.instance }} {{ $labels.axis }}: learned delay {{ $value | humanizePercentage }} off dead_time_s"
          description: >-
            The drive delay axis {{ $labels.axis }} on {{ $labels.instance }} learned
            differs from the configured dead_time_s by more than 40 %. The planner
            uses the learned value, so moves are still placed right; but the config no
            longer describes the drive (a drive parameter, a laser or the PLC link
            changed), and a reset (command 4) or a new state directory would start
            from the wrong value.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranelearneddelaydrift"

      - alert: CraneLearnedSpeedRatioDrift
        expr: abs(crane:learned_speed_ratio_drift:ratio) > 0.05
        for: 15m
        labels:
          severity: info
        annotations:
          summary: "{{ $labels.instance }} {{ $labels.axis }}: speed ratio {{ $value | humanizePercentage }} off 1.0"
          description: >-
            The measured/commanded speed ratio of axis {{ $labels.axis }} on
            {{ $labels.instance }} is more than 5 % away from 1.0: the drive runs
            that much slower or faster than its reference (slip, wheel wear, setpoint
            scaling). The planner compensates within 0.85-1.15; beyond it moves fail.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranelearnedspeedratiodrift"

      - alert: CraneModbusExceptions
        expr: crane:modbus_exceptions:rate5m * 300 > 10
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: Modbus exceptions rising"
          description: >-
            {{ $labels.instance }} answered {{ $value | printf "%.0f" }} Modbus requests
            with an exception in the last 5 minutes. A PLC that gets exceptions gets
            no data: its block's STATUS shows 16#80C1-16#80C3, and a PLC whose
            heartbeat writes fail loses the link.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranemodbusexceptions"

      - alert: CraneModbusDenied
        expr: crane:modbus_denied:rate5m * 300 > 5
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: Modbus clients denied"
          description: >-
            {{ $labels.instance }} turned away {{ $value | printf "%.0f" }} requests or
            connections in the last 5 minutes: writes from outside server.writers,
            connections from outside server.clients, frames the guard rejected.
            Something on the plant network talks to the crane that should not.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranemodbusdenied"

      - alert: CraneScrapeSlow
        expr: scrape_duration_seconds{job="crane-planner"} > 0.5
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: /metrics takes {{ $value | humanizeDuration }}"
          description: >-
            Scraping {{ $labels.instance }}/metrics has taken more than 0.5 s for
            5 minutes (it renders in well under a millisecond). The console shares the
            daemon's runtime and the network with the Modbus server: a slow console is
            a sign of a flood of console requests, a starved machine or a congested
            link to the PLC's network.
          runbook_url: "file:///usr/share/doc/crane-planner/OPERATIONS.md#cranescrapeslow"
