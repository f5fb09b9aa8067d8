# Prometheus alerting rules for fabloc replicas: load this file through `rule_files` in
# prometheus.yml (or wrap its group in a PrometheusRule for the Prometheus operator). They read
# what GET /metrics exports (server/metrics.h) and expect the scrape job to be named "fabloc"; if
# yours has another name, change the `job` selectors. What each alert means and what to do about it:
# docs/operations.md, one section per alert. tests/server/alert_rules_test.cc checks this file with
# promtool, runs its cases (tests/server/alert_rules_cases.yaml) and checks that a real server
# exports every metric and label the rules read.
groups:
  - name: fabloc
    rules:
      - alert: FablocDown
        expr: up{job="fabloc"} == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "fabloc replica {{ $labels.instance }} does not answer its scrapes"
          runbook: docs/operations.md#fablocdown

      - alert: FablocRestarting
        expr: changes(process_start_time_seconds{job="fabloc"}[30m]) > 2
        labels:
          severity: critical
        annotations:
          summary: "fabloc replica {{ $labels.instance }} started {{ $value }} times in 30 minutes"
          runbook: docs/operations.md#fablocrestarting

      - alert: FablocSiteFailed
        expr: fabloc_site_state{job="fabloc",state="FAILED"} == 1
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "site {{ $labels.site }} has no model on {{ $labels.instance }}: its localize calls are refused"
          runbook: docs/operations.md#fablocsitefailed

      - alert: FablocSiteTrainingTooLong
        expr: fabloc_site_state{job="fabloc",state="TRAINING"} == 1
        for: 1h
        labels:
          severity: warning
        annotations:
          summary: "site {{ $labels.site }} has trained for over an hour on {{ $labels.instance }} without a model to serve"
          runbook: docs/operations.md#fablocsitetrainingtoolong

      - alert: FablocSiteServingAnOlderModel
        expr: >
          fabloc_site_error{job="fabloc"} == 1
          and on (instance, site) fabloc_site_state{job="fabloc",state="SERVING"} == 1
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "site {{ $labels.site }}: a retraining or a newer stored version failed on {{ $labels.instance }}; the model before it serves"
          runbook: docs/operations.md#fablocsiteservinganoldermodel

      - alert: FablocLocalizeErrors
        expr: >
          sum by (instance) (rate(fabloc_requests_total{job="fabloc",method=~"Localize|LocalizeBatch",code=~"INTERNAL|UNKNOWN|DATA_LOSS|UNAVAILABLE"}[5m]))
          / sum by (instance) (rate(fabloc_requests_total{job="fabloc",method=~"Localize|LocalizeBatch"}[5m]))
          > 0.01
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "{{ $value | humanizePercentage }} of localize calls on {{ $labels.instance }} fail on the server's side"
          runbook: docs/operations.md#fabloclocalizeerrors

      - alert: FablocRefusingWork
        expr: rate(fabloc_rejected_total{job="fabloc",pool="localize"}[5m]) > 0
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} refuses localize calls (RESOURCE_EXHAUSTED / 503): its queue is full"
          runbook: docs/operations.md#fablocrefusingwork

      - alert: FablocQueueBacklog
        expr: >
          fabloc_queue_depth{job="fabloc",pool="localize"}
          / fabloc_queue_capacity{job="fabloc",pool="localize"}
          > 0.5
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}'s localize queue is {{ $value | humanizePercentage }} full"
          runbook: docs/operations.md#fablocqueuebacklog

      - alert: FablocLocalizeSlow
        expr: >
          histogram_quantile(0.99,
            sum by (instance, le) (rate(fabloc_request_duration_seconds_bucket{job="fabloc",method="Localize"}[5m])))
          > 0.05
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "99 % of localize calls on {{ $labels.instance }} take up to {{ $value | humanizeDuration }}"
          runbook: docs/operations.md#fabloclocalizeslow

      - alert: FablocFileDescriptorsRunningOut
        expr: process_open_fds{job="fabloc"} / process_max_fds{job="fabloc"} > 0.8
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} holds {{ $value | humanizePercentage }} of its file descriptors"
          runbook: docs/operations.md#fablocfiledescriptorsrunningout

      - alert: FablocMixedVersions
        expr: count(count by (version, model_format) (fabloc_build_info{job="fabloc"})) > 1
        for: 1h
        labels:
          severity: warning
        annotations:
          summary: "fabloc replicas have run {{ $value }} different builds for over an hour"
          runbook: docs/operations.md#fablocmixedversions
