# Solves are CPU-bound: scale on CPU. A busy pod answers 503 + Retry-After rather than queueing,
# so clients retry on another replica while new ones start.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: wheelopt
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: wheelopt
  minReplicas: 2
  maxReplicas: 20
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
