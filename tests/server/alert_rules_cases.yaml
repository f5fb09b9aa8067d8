# Cases for deploy/prometheus/fabloc-alerts.yaml, run by `promtool test rules` (from
# tests/server/alert_rules_test.cc): per alert, a replica whose series should fire it, at the time
# it should and not before, beside a healthy replica that should not.
rule_files:
  - ../../deploy/prometheus/fabloc-alerts.yaml
evaluation_interval: 1m
tests:
  - interval: 1m
    input_series:
      - series: 'up{job="fabloc",instance="a"}'
        values: '1 1 0 0 0 0 0'
      - series: 'up{job="fabloc",instance="b"}'
        values: '1x6'
    alert_rule_test:
      - eval_time: 3m
        alertname: FablocDown
        exp_alerts: []
      - eval_time: 5m
        alertname: FablocDown
        exp_alerts:
          - exp_labels: {severity: critical, job: fabloc, instance: a}
            exp_annotations:
              summary: "fabloc replica a does not answer its scrapes"
              runbook: docs/operations.md#fablocdown

  - interval: 1m
    input_series:
      - series: 'process_start_time_seconds{job="fabloc",instance="a"}'
        values: '100 100 160 160 220 220 280 280'
      - series: 'process_start_time_seconds{job="fabloc",instance="b"}'
        values: '100 100 160 160 220 220 220 220'
    alert_rule_test:
      - eval_time: 5m
        alertname: FablocRestarting
        exp_alerts: []
      - eval_time: 7m
        alertname: FablocRestarting
        exp_alerts:
          - exp_labels: {severity: critical, job: fabloc, instance: a}
            exp_annotations:
              summary: "fabloc replica a started 3 times in 30 minutes"
              runbook: docs/operations.md#fablocrestarting

  - interval: 1m
    input_series:
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="lonely",state="FAILED"}'
        values: '1x10'
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="campus",state="SERVING"}'
        values: '1x10'
      - series: 'fabloc_site_error{job="fabloc",instance="a",site="lonely"}'
        values: '1x10'
      - series: 'fabloc_site_error{job="fabloc",instance="a",site="campus"}'
        values: '0x10'
    alert_rule_test:
      - eval_time: 4m
        alertname: FablocSiteFailed
        exp_alerts: []
      - eval_time: 6m
        alertname: FablocSiteFailed
        exp_alerts:
          - exp_labels: {severity: critical, job: fabloc, instance: a, site: lonely, state: FAILED}
            exp_annotations:
              summary: "site lonely has no model on a: its localize calls are refused"
              runbook: docs/operations.md#fablocsitefailed
      # A site without a model is FablocSiteFailed's, not this alert's.
      - eval_time: 10m
        alertname: FablocSiteServingAnOlderModel
        exp_alerts: []

  - interval: 1m
    input_series:
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="slow",state="TRAINING"}'
        values: '1x70'
      # Trained in half an hour, then serves: the state series changes, the TRAINING one ends.
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="quick",state="TRAINING"}'
        values: '1x30 _x40'
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="quick",state="SERVING"}'
        values: '_x30 1x40'
    alert_rule_test:
      - eval_time: 50m
        alertname: FablocSiteTrainingTooLong
        exp_alerts: []
      - eval_time: 65m
        alertname: FablocSiteTrainingTooLong
        exp_alerts:
          - exp_labels: {severity: warning, job: fabloc, instance: a, site: slow, state: TRAINING}
            exp_annotations:
              summary: "site slow has trained for over an hour on a without a model to serve"
              runbook: docs/operations.md#fablocsitetrainingtoolong

  - interval: 1m
    input_series:
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="campus",state="SERVING"}'
        values: '1x15'
      - series: 'fabloc_site_error{job="fabloc",instance="a",site="campus"}'
        values: '0 0 1x13'
      - series: 'fabloc_site_state{job="fabloc",instance="a",site="mall",state="SERVING"}'
        values: '1x15'
      - series: 'fabloc_site_error{job="fabloc",instance="a",site="mall"}'
        values: '0x15'
    alert_rule_test:
      - eval_time: 8m
        alertname: FablocSiteServingAnOlderModel
        exp_alerts: []
      - eval_time: 13m
        alertname: FablocSiteServingAnOlderModel
        exp_alerts:
          - exp_labels: {severity: warning, job: fabloc, instance: a, site: campus}
            exp_annotations:
              summary: "site campus: a retraining or a newer stored version failed on a; the model before it serves"
              runbook: docs/operations.md#fablocsiteservinganoldermodel

  - interval: 1m
    input_series:
      # a: 5 of every 100 localize calls fail on the server's side.
      - series: 'fabloc_requests_total{job="fabloc",instance="a",protocol="http",method="Localize",site="campus",code="OK"}'
        values: '0+95x20'
      - series: 'fabloc_requests_total{job="fabloc",instance="a",protocol="grpc",method="Localize",site="campus",code="INTERNAL"}'
        values: '0+5x20'
      # b: as many calls refused for the caller's own mistakes: not the server's failure.
      - series: 'fabloc_requests_total{job="fabloc",instance="b",protocol="http",method="Localize",site="campus",code="OK"}'
        values: '0+50x20'
      - series: 'fabloc_requests_total{job="fabloc",instance="b",protocol="http",method="Localize",site="campus",code="INVALID_ARGUMENT"}'
        values: '0+50x20'
    alert_rule_test:
      - eval_time: 3m
        alertname: FablocLocalizeErrors
        exp_alerts: []
      - eval_time: 12m
        alertname: FablocLocalizeErrors
        exp_alerts:
          - exp_labels: {severity: critical, instance: a}
            exp_annotations:
              summary: "5% of localize calls on a fail on the server's side"
              runbook: docs/operations.md#fabloclocalizeerrors

  - interval: 1m
    input_series:
      - series: 'fabloc_rejected_total{job="fabloc",instance="a",pool="localize"}'
        values: '0+10x30'
      - series: 'fabloc_rejected_total{job="fabloc",instance="a",pool="train"}'
        values: '0+1x30'
      - series: 'fabloc_rejected_total{job="fabloc",instance="b",pool="localize"}'
        values: '0x30'
    alert_rule_test:
      - eval_time: 6m
        alertname: FablocRefusingWork
        exp_alerts: []
      - eval_time: 15m
        alertname: FablocRefusingWork
        exp_alerts:
          - exp_labels: {severity: warning, job: fabloc, instance: a, pool: localize}
            exp_annotations:
              summary: "a refuses localize calls (RESOURCE_EXHAUSTED / 503): its queue is full"
              runbook: docs/operations.md#fablocrefusingwork

  - interval: 1m
    input_series:
      - series: 'fabloc_queue_depth{job="fabloc",instance="a",pool="localize"}'
        values: '0 0 192x10'
      - series: 'fabloc_queue_capacity{job="fabloc",instance="a",pool="localize"}'
        values: '256x12'
      - series: 'fabloc_queue_depth{job="fabloc",instance="b",pool="localize"}'
        values: '10x12'
      - series: 'fabloc_queue_capacity{job="fabloc",instance="b",pool="localize"}'
        values: '256x12'
    alert_rule_test:
      - eval_time: 5m
        alertname: FablocQueueBacklog
        exp_alerts: []
      - eval_time: 8m
        alertname: FablocQueueBacklog
        exp_alerts:
          - exp_labels: {severity: warning, job: fabloc, instance: a, pool: localize}
            exp_annotations:
              summary: "a's localize queue is 75% full"
              runbook: docs/operations.md#fablocqueuebacklog

  - interval: 1m
    input_series:
      # a: every call takes between 50 and 100 ms; b: under 5 ms.
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="a",protocol="http",method="Localize",site="campus",le="0.005"}'
        values: '0x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="a",protocol="http",method="Localize",site="campus",le="0.05"}'
        values: '0x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="a",protocol="http",method="Localize",site="campus",le="0.1"}'
        values: '0+100x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="a",protocol="http",method="Localize",site="campus",le="+Inf"}'
        values: '0+100x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="b",protocol="http",method="Localize",site="campus",le="0.005"}'
        values: '0+100x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="b",protocol="http",method="Localize",site="campus",le="0.05"}'
        values: '0+100x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="b",protocol="http",method="Localize",site="campus",le="0.1"}'
        values: '0+100x20'
      - series: 'fabloc_request_duration_seconds_bucket{job="fabloc",instance="b",protocol="http",method="Localize",site="campus",le="+Inf"}'
        values: '0+100x20'
    alert_rule_test:
      - eval_time: 5m
        alertname: FablocLocalizeSlow
        exp_alerts: []
      - eval_time: 15m
        alertname: FablocLocalizeSlow
        exp_alerts:
          - exp_labels: {severity: warning, instance: a}
            exp_annotations:
              summary: "99 % of localize calls on a take up to 99.5ms"
              runbook: docs/operations.md#fabloclocalizeslow

  - interval: 1m
    input_series:
      - series: 'process_open_fds{job="fabloc",instance="a"}'
        values: '900x15'
      - series: 'process_max_fds{job="fabloc",instance="a"}'
        values: '1000x15'
      - series: 'process_open_fds{job="fabloc",instance="b"}'
        values: '100x15'
      - series: 'process_max_fds{job="fabloc",instance="b"}'
        values: '1000x15'
    alert_rule_test:
      - eval_time: 5m
        alertname: FablocFileDescriptorsRunningOut
        exp_alerts: []
      - eval_time: 12m
        alertname: FablocFileDescriptorsRunningOut
        exp_alerts:
          - exp_labels: {severity: warning, job: fabloc, instance: a}
            exp_annotations:
              summary: "a holds 90% of its file descriptors"
              runbook: docs/operations.md#fablocfiledescriptorsrunningout

  - interval: 5m
    input_series:
      # A rollout that stalls: a takes the new build at 10 minutes, b never does.
      - series: 'fabloc_build_info{job="fabloc",instance="a",version="0.1.0",model_format="11"}'
        values: '1x1 _x30'
      - series: 'fabloc_build_info{job="fabloc",instance="a",version="0.2.0",model_format="12"}'
        values: '_x1 1x30'
      - series: 'fabloc_build_info{job="fabloc",instance="b",version="0.1.0",model_format="11"}'
        values: '1x31'
    alert_rule_test:
      - eval_time: 50m
        alertname: FablocMixedVersions
        exp_alerts: []
      - eval_time: 80m
        alertname: FablocMixedVersions
        exp_alerts:
          - exp_labels: {severity: warning}
            exp_annotations:
              summary: "fabloc replicas have run 2 different builds for over an hour"
              runbook: docs/operations.md#fablocmixedversions

  - interval: 5m
    input_series:
      # A rollout that finishes in half an hour: a takes the new build at 10 minutes, b at 30.
      - series: 'fabloc_build_info{job="fabloc",instance="a",version="0.1.0",model_format="11"}'
        values: '1x1 _x30'
      - series: 'fabloc_build_info{job="fabloc",instance="a",version="0.2.0",model_format="12"}'
        values: '_x1 1x30'
      - series: 'fabloc_build_info{job="fabloc",instance="b",version="0.1.0",model_format="11"}'
        values: '1x5 _x26'
      - series: 'fabloc_build_info{job="fabloc",instance="b",version="0.2.0",model_format="12"}'
        values: '_x5 1x26'
    alert_rule_test:
      - eval_time: 150m
        alertname: FablocMixedVersions
        exp_alerts: []
