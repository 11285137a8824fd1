apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: tactool-planner
spec:
  maxUnavailable: 1
  selector:
    matchLabels: { app: tactool-planner }
