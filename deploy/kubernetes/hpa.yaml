# Localization is CPU-bound: scale on CPU use against the request (500m). New replicas load the
# stored models from the shared volume, so they are ready in seconds.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: fabloc
  labels:
    app.kubernetes.io/name: fabloc
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: fabloc
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
